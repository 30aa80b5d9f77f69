"""The float32 grid path's table of a radial lens' lift ``(cos θ, g, h)`` in ``r²``.

A table model's (Brown–Conrady, Kannala–Brandt, FOV) float32 field takes the lift of every
pixel from linear pieces in ``r²`` (``_lift_table``, within ``_LIFT_ERROR`` of the float64
lift), built once per camera and range; a new camera's small image skips it
(``_table_for``). Used by ``_lens.RadialLens._fill_float32``.
"""

from __future__ import annotations

import collections
import functools
from typing import Any

import numpy as np

from ._base import FloatArray

__all__ = ["LIFT_NODES", "LiftTable", "from_table", "table_for"]


def from_table(
    table: LiftTable, r2: FloatArray, clamp: float | None
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``cos θ``, ``g`` and ``h`` at ``r²`` from the table (float32)."""
    scale, _, (c0, c1, g0, g1, h0, h1) = table
    t = r2 * scale
    jf = np.trunc(t)
    if clamp is not None:  # pixels beyond the table (recomputed or invalid)
        np.minimum(jf, clamp, out=jf)
    t -= jf
    j = jf.astype(np.intp)
    out = []
    for f0, f1 in ((c0, c1), (g0, g1), (h0, h1)):
        f = f1.take(j)
        f *= t
        f += f0.take(j)
        out.append(f)
    return out[0], out[1], out[2]


#: Intervals of the float32 grid path's table of the lift ...
LIFT_NODES = 1 << 16
#: ... trusted where its error at the intervals' midpoints stays below this (absolute for
#: ``cos θ``, relative for ``g``, relative to ``g²`` for ``h``: each well below ε₃₂).
_LIFT_ERROR = 2e-8


#: ``(intervals per unit r², trusted r², (c0, c1, g0, g1, h0, h1))``.
LiftTable = tuple[
    float, float, tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]
]


#: A table costs ``2 · LIFT_NODES`` lifts: below this many pixels a camera's first float32
#: field is computed in float64 instead (one lift per pixel), and its table is built on its
#: second field (``table_for``). At 320×240 the table cost several times the field.
_TABLE_PIXELS = 2 * LIFT_NODES
#: The (camera, range) keys asked for lately (at most ``_SEEN_MAX``, the oldest dropped).
_SEEN: collections.OrderedDict[tuple[Any, float], bool] = collections.OrderedDict()
_SEEN_MAX = 256


def table_for(camera: Any, top: float, pixels: int) -> LiftTable | None:
    """The lift's table (``_lift_table``), or None for a new camera's small image.

    A camera (with ``top``) asked for before, or an image of ``_TABLE_PIXELS`` or more,
    gets the table; otherwise the key is remembered and None returned.
    """
    key = (camera, top)
    seen = _SEEN.pop(key, False)  # each step atomic (threads may share the record)
    _SEEN[key] = True
    while len(_SEEN) > _SEEN_MAX:
        try:
            _SEEN.popitem(last=False)
        except KeyError:  # emptied by another thread
            break
    if not seen and pixels < _TABLE_PIXELS:
        return None
    return _lift_table(camera, top)


@functools.lru_cache(maxsize=8)  # 1.5 MiB each
def _lift_table(camera: Any, top: float) -> LiftTable:
    """Linear pieces of the lift ``(cos θ, g, h)`` in ``r²`` over ``[0, top]``, in float32.

    Returns ``(intervals per unit r², trusted, (c0, c1, g0, g1, h0, h1))``: on interval
    ``j`` the value is ``f0[j] + t f1[j]`` with ``t = r² · scale − j``; ``trusted`` is the
    ``r²`` up to which every interval is valid, finite and within ``_LIFT_ERROR`` of the
    float64 ``_lift`` at its midpoint. One spare interval past ``top`` absorbs rounding.
    """
    top = max(top, 1e-12)
    step = top / LIFT_NODES
    nodes = np.arange(LIFT_NODES + 2) * step
    mid = (np.arange(LIFT_NODES + 1) + 0.5) * step
    with np.errstate(all="ignore"):
        c, g, h, ok = camera._lift(np.sqrt(nodes))
        cm, gm, hm, okm = camera._lift(np.sqrt(mid))
        error = np.abs(0.5 * (c[:-1] + c[1:]) - cm)
        error = np.maximum(error, np.abs(0.5 * (g[:-1] + g[1:]) - gm) / gm)
        error = np.maximum(error, np.abs(0.5 * (h[:-1] + h[1:]) - hm) / (gm * gm))
    good = ok[:-1] & ok[1:] & okm & (error < _LIFT_ERROR)
    first_bad = int(np.argmin(good)) if not good.all() else LIFT_NODES + 1
    pieces = tuple(a.astype(np.float32) for f in (c, g, h) for a in (f[:-1], f[1:] - f[:-1]))
    c0, c1, g0, g1, h0, h1 = pieces
    return 1.0 / step, first_bad * step, (c0, c1, g0, g1, h0, h1)
