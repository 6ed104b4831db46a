demonstration: {n_demos: 1, duration_s: 3000}
