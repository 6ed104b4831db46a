board: {drawing_width_m: 1e-6}
demonstration: {n_demos: 1, duration_s: 3}
