demonstration: {shape: GShape}
board: {center: [0.0, 0.0, 0.05], normal: [0, 0, 1]}
force: {goal_N: 10}
