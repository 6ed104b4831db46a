demonstration: {shape: Angle}
board: {center: [0.45, 0.10, 0.05], normal: [0, 0, 1]}
force: {goal_N: 10}
