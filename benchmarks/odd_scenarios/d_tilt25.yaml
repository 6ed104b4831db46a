demonstration: {shape: CShape}
board: {center: [0.45, 0.0, 0.15], normal: [-0.4226, 0, 0.9063]}
force: {goal_N: 8}
