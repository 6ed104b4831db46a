# A short skill (one 3 s demonstration, no obstacles) for comparing the registered
# controllers in a reproduction (docs/RESULTS.md, "The RBFNN controllers"): run with
# --set reproduction.controller=NAME --set sensing.profile=PROFILE.
demonstration:
  n_demos: 1
  duration_s: 3.0
obstacles: []
