simulation: {time_step: 0.1}
