demonstration: {shape: GShape}
board: {center: [0.45, 0.10, 0.45], normal: [-1, 0, 0]}
force: {goal_N: 10}
obstacles: [{center: [0.45, 0.175, 0.6], radius: 0.05}]
d_min_m: 0.0
sensing: {profile: ideal}
