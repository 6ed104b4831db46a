board: {center: [.nan, 0.1, 0.45], normal: [-1, 0, 0]}
