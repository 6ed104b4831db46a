demonstration: {duration_s: .inf}
