"""One run of the method and its outputs: the pipeline (:mod:`.pipeline`: demonstrations,
learning, reproduction), the checks before simulating (:mod:`.preflight`), the verdict and
metrics (:mod:`.verdict`, :mod:`.evaluation`), the report, plots and replay, the press baseline
job (:mod:`.baseline`), and the Dask engine independent simulations run on
(:mod:`.executor`).

Sits below :mod:`fmil_drake.trials` (a sweep runs many of these runs) and above the tasks.
"""
