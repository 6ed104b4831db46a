board: {center: [0.45, 0.1, 0.45], normal: [-1, 0, .inf]}
