# Continuous wiping in circles (beyond the paper, issue 15): the teacher wipes the packaged
# region in loops carried along two rows (a person's pace and pressure, seeded).  The skill
# learns the loop once, as a rhythmic DMP (skill.rhythm), and the slow stroke that carries it
# and the pressing force as the discrete DMPs; the reproduction repeats the loop at its
# learned pace around the generated stroke, on the same uncertain surface as `cleaning`.
# The loop's size and pace may change while it wipes (reproduction.rhythm.changes): here
# the robot wipes 1.5 times as long as the teacher (36 s: more turns, not slower ones) and,
# from 18 s on, in loops a quarter larger at 0.8 of the pace (blended in over 1 s).
task: cleaning
cleaning:
  pattern: circular
  region_m: [0.16, 0.10]
  # The loops run 0.3 of the wiped band's half-width from the edge (overhanging it a few mm at
  # the rows' ends, as a person wipes over it): at 0.6 the circles leave the corners, 5 % of
  # the region counted from the contact patches (docs/RESULTS.md).
  edge_inset_fraction: 0.3
demonstration:
  n_demos: 3
  duration_s: 24.0
board:
  center: [0.55, 0.10, 0.0]
  normal: [0.0, 0.0, 1.0]
force:
  goal_N: 10.0
seed: 0
skill:
  rhythm:
    enabled: true
reproduction:
  board_offset_m: -0.008
  board_tilt_deg: 4.0
  duration_s: 36.0
  rhythm:
    changes:
      - {at_s: 18.0, amplitude: 1.25, frequency_scale: 0.8}
sensing:
  profile: e-series
