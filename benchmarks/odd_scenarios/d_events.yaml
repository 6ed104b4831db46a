demonstration: {shape: GShape}
board: {center: [0.45, 0.10, 0.45], normal: [-1, 0, 0]}
force: {goal_N: 10}
events:
  - {at_s: 1.0, obstacle_appears: {center: [0.30, 0.0, 0.7], radius: 0.02}}
  - {at_s: 2.0, push: {link: forearm_link, force_N: [0, 0, -20], duration_s: 0.3}}
  - {at_s: 2.5, surface_moves: {offset_m: 0.003, tilt_deg: 1.0}}
