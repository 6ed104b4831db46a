demonstration: {shape: GShape}
board: {center: [0.45, 0.10, 0.45], normal: [-1, 0, 0]}
force: {goal_N: 10}
reproduction: {board_offset_m: 0.01, board_tilt_deg: 5, board_tilt_y_deg: -5}
