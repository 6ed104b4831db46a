control: {period_s: 0.0015}
