# A motion against its time-stretched noisy copy: warped distance, DTW and Euclidean (8 tasks, ~10 s on 2 workers).
study: compare
fixed:
  samples: 60
  knots: 30
vary:
  stretch: [1.0, 1.2, 1.4, 1.7]
  R_v: [0.001, 0.01]
