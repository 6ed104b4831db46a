demonstration: {shape: GShape}
board: {center: [0.70, 0.10, 0.40], normal: [-1, 0, 0]}
force: {goal_N: 10}
