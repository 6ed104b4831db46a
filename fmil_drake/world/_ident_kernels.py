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
    ``vb``), both in one loop (two independent recurrences overlap)."""
    za = 0.0
    zb = 0.0
    if vb > 0.0:
        for i in range(v.shape[0]):
            xa = -max(min(v[i] / va, 1.0), -1.0)
            xb = -max(min(v[i] / vb, 1.0), -1.0)
            ya = za + b0 * xa
            yb = zb + b0 * xb
            A[i, 1] = ya
            A[i, 2] = yb
            za = xa * b1 - ya * a1
            zb = xb * b1 - yb * a1
    else:
        for i in range(v.shape[0]):
            xa = -max(min(v[i] / va, 1.0), -1.0)
            ya = za + b0 * xa
            A[i, 1] = ya
            za = xa * b1 - ya * a1
