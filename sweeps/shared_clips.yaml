# The puppet imitating each of the two shared clips, quick settings, two seeds: 4 tasks.
# Runs once studies/puppet.py provides PuppetConfig/run; paths are relative to the repository root.
study: puppet
fixed:
  seconds: 1.5
  knots: 31
  starts: 2
  max_iterations: 150
  time_limit: 40.0
  workers: 1
vary:
  reference+asf:
    - [../shared/mocap/cmu_94_05_indian_dance_30fps.bvh, null]
    - [../shared/mocap/cmu_05_02.amc, ../shared/mocap/cmu_05.asf]
  seed: [0, 1]
