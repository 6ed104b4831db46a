task: plugging
plugging: {reproduction_socket_offset_m: [0.4, 0.3]}
board: {center: [0.45, 0.10, 0.45], normal: [-1, 0, 0]}
force: {goal_N: 8}
