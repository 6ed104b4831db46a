# An experiment, not a product scenario: the default scenario at a 2 ms plant and control
# period (500 Hz, the rate of Universal Robots' e-Series controllers) instead of 1 ms, with
# the RBFNN gains retuned for the longer step: P2 = 0.6 M_kk / dt (0.4 at 1 ms; 0.8 here made
# the light wrist oscillate), P1 = 75 1/s, adaptation bandwidth 200 1/s (gamma dt = 0.4).
#
#     .venv/bin/fmil-drake run benchmarks/500hz_experiment.yaml --out runs/500hz
#
# It meets every target of the default scenario at over 5x real time, but not the shorter
# variants' (a 10 s drawing at 5 N loses contact at the GShape's cusp): docs/RESULTS.md,
# "Reproduction speed".
demonstration:
  shape: GShape
  n_demos: 3
  duration_s: 30.0
board:
  center: [0.45, 0.10, 0.45]
  normal: [-1.0, 0.0, 0.0]
  drawing_width_m: 0.20
force:
  goal_N: 10.0
obstacles:
  - {center: [0.45, 0.175, 0.6], radius: 0.05}
  - {center: [0.425, 0.275, 0.275], radius: 0.05}
d_min_m: 0.06
seed: 0
simulation:
  time_step: 0.002
rbfnn:
  p1: [75.0, 75.0, 75.0, 75.0, 75.0, 75.0]
  p2: [127.5, 322.5, 172.5, 5.25, 1.3125, 0.03975]
  adaptation_bandwidth: 200.0
