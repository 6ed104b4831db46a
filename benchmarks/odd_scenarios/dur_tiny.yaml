demonstration: {n_demos: 1, duration_s: 1e-6}
