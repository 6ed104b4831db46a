task: plugging
demonstration: {n_demos: 1, duration_s: 6}
plugging: {socket_rotation_deg: 90, reproduction_socket_rotation_deg: 180}
board: {center: [0.45, 0.10, 0.45], normal: [-1, 0, 0]}
force: {goal_N: 3}
