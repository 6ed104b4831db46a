demonstration: {shape: GShape}
board: {center: [0.45, 0.0, 0.2], normal: [-0.6428, 0, 0.7660]}
force: {goal_N: 10}
