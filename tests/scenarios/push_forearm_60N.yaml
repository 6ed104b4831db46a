# As push_forearm.yaml with a 60 N push for 0.5 s: the phantom tip force passes the force
# layer's protective limit (docs/RESULTS.md, "Events").
demonstration:
  n_demos: 1
  duration_s: 10.0
obstacles: []
events:
  - {at_s: 16.0, push: {link: forearm_link, force_N: [0, 0, -60], duration_s: 0.5}}
