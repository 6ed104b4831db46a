seed: 99999999999999999999
demonstration: {n_demos: 1, duration_s: 3}
