robot: {q0: [.nan, 0, 0, 0, 0, 0]}
