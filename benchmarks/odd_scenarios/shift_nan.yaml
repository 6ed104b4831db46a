reproduction: {shift_m: [.nan, 0]}
