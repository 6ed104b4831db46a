task: plugging
plugging: {socket_offset_m: [0.05, -0.05], reproduction_socket_offset_m: [-0.05, 0.05], reproduction_socket_rotation_deg: 30}
board: {center: [0.45, 0.10, 0.45], normal: [-1, 0, 0]}
force: {goal_N: 8}
