demonstration: {shape: GShape}
board: {center: [0.45, 0.10, 0.45], normal: [-1, 0, 0]}
force: {goal_N: 5}
reproduction: {force_goal_N: 25}
sensing: {profile: ideal}
