# A motion against its time-stretched noisy copy: warped distance, DTW and Euclidean (8 tasks, a few s on 2 workers).
# The warped distance is the DP + projected Newton solver (workbench.compare.warp_dp, the default), whose
# reported value is the exact cost (1)/(5) at its warp; tolerance is its relative convergence tolerance
# (knots only matter for the transcription, solver=snopt, which a task of the compare study cannot select).
study: compare
fixed:
  samples: 60
  knots: 30
  tolerance: 1e-6
vary:
  stretch: [1.0, 1.2, 1.4, 1.7]
  R_v: [0.001, 0.01]
