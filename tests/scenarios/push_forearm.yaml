# The default drawing (one 10 s demonstration, no obstacles) with a person pushing the forearm
# for 0.3 s mid-drawing: docs/RESULTS.md, "Events".
demonstration:
  n_demos: 1
  duration_s: 10.0
obstacles: []
events:
  - {at_s: 16.0, push: {link: forearm_link, force_N: [0, 0, -20], duration_s: 0.3}}
