task: plugging
plugging: {socket_position_error_m: [0.002, -0.002]}
board: {center: [0.45, 0.10, 0.45], normal: [-1, 0, 0]}
force: {goal_N: 8}
sensing: {profile: ideal}
