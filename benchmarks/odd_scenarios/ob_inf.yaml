obstacles: [{center: [0.4, 0.1, 0.5], radius: .inf}]
