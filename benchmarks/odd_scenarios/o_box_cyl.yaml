demonstration: {shape: GShape, obstacles: absent}
board: {center: [0.45, 0.10, 0.45], normal: [-1, 0, 0]}
force: {goal_N: 10}
obstacles:
  - {box: {center: [0.40, -0.05, 0.55], size: [0.04, 0.04, 0.04], rpy_deg: [0, 0, 30]}}
  - {cylinder: {center: [0.40, 0.25, 0.35], radius: 0.015, length: 0.06, axis: [1, 0, 0]}}
d_min_m: 0.03
