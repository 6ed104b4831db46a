# Reproduces: a sphere lying on the teacher's drawing path on the default wall board; the pen
# runs into it during the demonstration (the teacher ignores obstacles).
# Sphere centre = the recording-0 tip reference at t = 1.5 s of a 6 s drawing
# ([0.45, 0.171, 0.523]) moved 10 mm off the board (x 0.44), radius 0.03 m.
# Measured (Drake signed distances along the demonstration's joint path, recording 0):
#   tip POINT path to the sphere: min -20.0 mm (t = 1.50 s: the tip is 20 mm inside it);
#   start +130.6 mm, goal +76.1 mm
#   pen/holder -25.0 mm (t = 1.50 s), pen/tip also penetrating; wrist_3_link +80.0 mm,
#   wrist_2_link +82.3 mm, wrist_1_link +117.3 mm, forearm +140.3 mm
# Run (before the checks): exit 1 in 7.8 s, after the demonstration: "tip path needs joint
#   shoulder_pan_joint velocity beyond its limit at t = 3.191 s" (reproduction IK).  Simulated demo:
#   pen deflected up to 64 mm off the teacher's path, true force up to 361 N, contact 0.31,
#   wrist_2 torque at 100 % of its limit.  (Same exit 1 with reproduction.duration_s 15 or
#   obstacle_refinement false: the corrupted demo itself makes the skill too fast.)
#   With the checks: exit 2, "pen holder goes 25.0 mm into obstacles[0] ... t = 1.56 s"
#   (the teacher's stroke is now eased in and out: times moved slightly).
demonstration:
  shape: GShape
  n_demos: 1
  duration_s: 6.0
board:
  center: [0.45, 0.10, 0.45]
  normal: [-1.0, 0.0, 0.0]
  drawing_width_m: 0.20
force:
  goal_N: 10.0
obstacles:
  - {center: [0.44, 0.171, 0.523], radius: 0.03}
d_min_m: 0.06
seed: 0
