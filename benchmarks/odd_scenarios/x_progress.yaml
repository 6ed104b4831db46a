demonstration: {shape: Multi_Models_1}
board: {center: [0.45, 0.10, 0.45], normal: [-1, 0, 0]}
force: {goal_N: 10}
skill: {time_alignment: progress}
sensing: {profile: ideal}
