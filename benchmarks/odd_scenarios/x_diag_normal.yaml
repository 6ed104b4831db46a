demonstration: {shape: GShape}
board: {center: [0.4, 0.3, 0.4], normal: [-0.7, -0.7, 0.1]}
force: {goal_N: 10}
sensing: {profile: ideal}
