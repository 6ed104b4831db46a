force: {goal_N: .inf}
