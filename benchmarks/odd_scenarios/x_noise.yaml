demonstration: {shape: GShape}
board: {center: [0.45, 0.10, 0.45], normal: [-1, 0, 0]}
force: {goal_N: 10}
sensor_noise: {q_std: 0.001, v_std: 0.01}
sensing: {profile: ideal}
