"""Compiled inner loop of the identification's friction-shape search (numba).

:func:`~fmil_drake.world.identification._joint_shape` evaluates its variable-projection cost
some ten thousand times per identification, each a pass over the whole record.  In numpy one
evaluation saturates the speed twice (``clip(v / speed, -1, 1)``) and passes each through
``scipy.signal.lfilter``, then stacks the columns; here one loop writes them into the
caller's column buffer, with ``lfilter``'s own recurrence (direct form II transposed:
``y = z + b0 x``, ``z = b1 x - a1 y``): the same columns to the bit, so the normal equations
(numpy's, as before) and the whole fit are unchanged.  Compiled on first use and cached on
disk (``cache=True``): later processes load it.
"""

from __future__ import annotations

from numba import njit


@njit(cache=True)
def lagged_saturations(v, b0, b1, a1, va, vb, A):
    """Into ``A``'s columns 1 (and 2, where ``vb > 0``):
    ``lfilter([b0, b1], [1, a1], -clip(v / speed, -1, 1))`` for the speeds ``va`` (and
    ``vb``)."""
    for c in range(2 if vb > 0.0 else 1):
        speed = va if c == 0 else vb
        z = 0.0
        for i in range(v.shape[0]):
            x = -max(min(v[i] / speed, 1.0), -1.0)
            y = z + b0 * x
            A[i, c + 1] = y
            z = x * b1 - y * a1
