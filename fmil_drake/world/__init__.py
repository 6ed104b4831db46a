"""The simulated world: scene assembly (:mod:`.scene`), kinematics and joint paths
(:mod:`.kinematics`, :mod:`.trajectory`), the scene checks (:mod:`.scene_checks`) and the
arm's obstacle clearance (:mod:`.arm_clearance`), what the teacher does (:mod:`.teaching`,
:mod:`.teacher_plan`), sensing as a real UR5 has it (:mod:`.sensing`), the station (the
plant, its sensing, observer and filter as one Diagram: :mod:`.station`) and the identified
friction and payload model (:mod:`.identification`).

Builds on :mod:`fmil_drake.io`, :mod:`fmil_drake.systems` and :mod:`fmil_drake.learning`;
never on the diagrams, the run or the trials.
"""
