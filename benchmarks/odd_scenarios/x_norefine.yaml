demonstration: {shape: GShape, obstacles: absent}
board: {center: [0.45, 0.10, 0.45], normal: [-1, 0, 0]}
force: {goal_N: 10}
obstacles: [{center: [0.40, 0.10, 0.45], radius: 0.02}]
reproduction: {obstacle_refinement: false}
sensing: {profile: ideal}
