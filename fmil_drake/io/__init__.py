"""Files in and out: typed YAML loading (:mod:`.typed_yaml`), the scenario and its settings
(:mod:`.scenario`, :mod:`.settings`), the LASA data set (:mod:`.datasets`), demonstration files
(:mod:`.demonstrations`) and run folders written atomically (:mod:`.run_folder`).

Imports nothing above it but the task registry (:mod:`fmil_drake.tasks.registry`), which the
scenario asks for a task's settings type.
"""
