demonstration: {shape: Angle}
board: {center: [0.68, 0.10, 0.05], normal: [0, 0, 1]}
force: {goal_N: 10}
