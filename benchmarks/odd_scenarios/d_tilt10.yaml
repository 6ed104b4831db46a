demonstration: {shape: Sshape}
board: {center: [0.45, 0.0, 0.1], normal: [-0.1736, 0, 0.9848]}
force: {goal_N: 10}
