d_min_m: .nan
