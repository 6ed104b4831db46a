# Surface cleaning (paper Sec. 5.5, Fig. 10): a sponge wipes a 16 x 10 cm region of a table
# top.  The teacher wipes it 3 times in zig-zag strokes, pressing about 10 N, each time with a
# person's variability (row spacing, speed, pressure); the robot learns the stroke and its
# pressing profile and wipes again on a surface 8 mm lower than assumed and tilted 4 deg,
# neither of which the skill knows (the force layer finds the surface).
task: cleaning
cleaning:
  pattern: zigzag
  region_m: [0.16, 0.10]
demonstration:
  n_demos: 3
  duration_s: 24.0
board:
  center: [0.55, 0.10, 0.0]
  normal: [0.0, 0.0, 1.0]
force:
  goal_N: 10.0
robot:
  q0: [0.458, -1.61, -2.071, -1.031, 1.571, 0.0]   # elbow up, the sponge pointing down
seed: 0
# The demonstrations are re-timed onto their mean pace before the skill averages them
# (equal normalized times are equal shares of each one's stroke): averaged at equal times,
# the three jittered demonstrations cut one turn short (coverage 0.955 against 1.000,
# docs/RESULTS.md).
skill:
  time_alignment: progress
reproduction:
  board_offset_m: -0.008
  board_tilt_deg: 4.0
# The sponge is a compliant hydroelastic sphere on the rigid table (models/sponge/sponge.sdf,
# E = 100 kPa): its contact patches are what the coverage counts, and the teacher's stroke
# spacing is derived from the patch it predicts (cleaning.stroke_spacing_m null: 24 mm at
# 10 N).  Its force grows with the depth's square: 10 N at 6.2 mm, 2.9 kN/m tangent there.
# The force layer's prior is the sponge's secant stiffness at the force goal, F / d(F) =
# 10 N / 6.17 mm (the layer's depth is f / k; CleaningTask.sponge().secant_stiffness); the
# admittance is set for the tangent one (contact-loop bandwidth admittance_gain x stiffness,
# about 12 rad/s); the pen's gain (1e-3) would give the soft pad a 3 rad/s loop, and 0.006
# (18 rad/s) let the force and the sensorless estimate oscillate at 13-17 Hz under e-series
# (docs/RESULTS.md, "Cleaning (issue 15)").
# The surface may be up to 10 mm off and 5 deg tilted: the pad starts 15 mm above the assumed
# surface and searches at 20 mm/s (on the soft pad that touches down with about 0.4 N of
# overshoot), and the offset may reach 30 mm.
force_layer:
  nominal_stiffness_N_per_m: 1620.0
  admittance_gain: 0.004
  standoff_m: 0.015
  search_speed: 0.02
  max_speed: 0.02
  max_offset_m: 0.03
# The cleaning goals of issue 15 are the verdict's: the pad on the surface for at least 98 %
# of the wiping (the drawing's 95 % otherwise) and the force within 1 N RMS at any pressing
# force (no share of the goal: 1 N is the floor).
checks:
  min_contact_fraction: 0.98
  force_rmse_fraction: 0.0
sensing:
  profile: e-series
# Hydroelastic contact: the sponge meets the table in a contact patch (the pen and the arm
# keep point contact: they have no hydroelastic properties).
simulation:
  contact_model: hydroelastic_with_fallback
# The controller predicts the 2-period-old measured state forward (latency compensation) and
# keeps its latency-free gains: wiping drags the pad against the surface's friction (about
# 0.45 x the pressing force), which the gains cut to a third let wrist 2 lag by 10-16 mrad on
# a wall or at 25 N (the verdict's joint check fails); with it, 4-7 mrad (docs/RESULTS.md).
rbfnn:
  latency_compensation: true
# identify's press test, set for the soft sponge: from 5 mm above the assumed surface to 6 mm
# into it (the joint servo's compliance stops the pad about 2 mm in, some 7 N); it measured
# 2.9e3 N/m, the surface within 0.1 mm, and the force layer's feed-forward uses that
# (the pen's 1.5 mm press never reaches the pad's contact).
identification:
  press_standoff_m: 0.005
  press_depth_m: 0.006
