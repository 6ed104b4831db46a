# The default drawing (one 10 s demonstration) with an obstacle that appears while it runs,
# 5 s before the pen passes it, beside the G's left stroke (docs/RESULTS.md, "Events").
# Online (the default where a scenario has events) perception reports it at 13.5 s and the
# remainder is re-planned around it (the whole arm, by enhancement nodes); the new plan takes
# over reproduction.replan_latency_s (0.1 s) later, and the verdict's replan_latency check
# holds the re-planning's measured CPU time to that.  With reproduction.online: false
# nothing reacts and the arm comes within d_min of it.
demonstration:
  n_demos: 1
  duration_s: 10.0
obstacles: []
events:
  - {at_s: 13.5, obstacle_appears: {center: [0.45, -0.06, 0.43], radius: 0.04}}
