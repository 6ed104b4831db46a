"""The user's front: the command line (:mod:`.cli`, also ``python -m fmil_drake``) and the
notebooks' helpers (:mod:`.notebook`).  The top layer: everything else is below it."""
