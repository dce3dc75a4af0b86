"""
The floor of the physics-engine plant as non-overlapping friction tiles (DESIGN 24.2).

Pure geometry, no MuJoCo: a rectangular floor of friction ``mu`` with rectangular patches of
their own ``mu`` (a later patch covers an earlier one where they overlap) is cut into
axis-aligned rectangles, each of one friction, that tile the floor exactly. A wheel then
touches one tile at a time (two on a seam), so the friction under it is the map's value at
its contact point, never a sum of overlapping surfaces.
"""
from __future__ import annotations

from typing import List, NamedTuple, Sequence, Tuple

__all__ = ['Patch', 'Tile', 'friction_at', 'tiles']


class Patch(NamedTuple):
    """A rectangle ``[x_min, x_max] x [y_min, y_max]`` [m] of friction coefficient ``mu``."""

    x_min: float
    x_max: float
    y_min: float
    y_max: float
    mu: float


class Tile(NamedTuple):
    """One floor tile: a rectangle [m] and its friction coefficient."""

    x_min: float
    x_max: float
    y_min: float
    y_max: float
    mu: float


def friction_at(x: float, y: float, floor_mu: float, patches: Sequence[Patch]) -> float:
    """Return the friction coefficient of the map at ``(x, y)`` [m]: the last patch there."""
    mu = floor_mu
    for p in patches:
        if p.x_min <= x <= p.x_max and p.y_min <= y <= p.y_max:
            mu = p.mu
    return mu


def tiles(extent: Tuple[float, float, float, float], floor_mu: float,
          patches: Sequence[Patch]) -> List[Tile]:
    """
    Cut the floor ``extent = (x_min, x_max, y_min, y_max)`` [m] into tiles of one friction.

    The patches are clipped to the floor. The cuts run along every patch edge; the cells of
    one row with the same friction are merged into one tile, so a single patch inside the
    floor gives five tiles. The tiles cover ``extent`` exactly and do not overlap.
    """
    x0, x1, y0, y1 = extent
    inside = [p for p in patches if p.x_max > x0 and p.x_min < x1 and p.y_max > y0
              and p.y_min < y1 and p.x_max > p.x_min and p.y_max > p.y_min]
    xs = sorted({x0, x1, *(min(max(v, x0), x1) for p in inside for v in (p.x_min, p.x_max))})
    ys = sorted({y0, y1, *(min(max(v, y0), y1) for p in inside for v in (p.y_min, p.y_max))})
    out: List[Tile] = []
    for ya, yb in zip(ys, ys[1:]):
        yc = 0.5 * (ya + yb)
        start, mu_run = xs[0], None
        for xa, xb in zip(xs, xs[1:]):
            mu = friction_at(0.5 * (xa + xb), yc, floor_mu, inside)
            if mu_run is None:
                start, mu_run = xa, mu
            elif mu != mu_run:
                out.append(Tile(start, xa, ya, yb, mu_run))
                start, mu_run = xa, mu
        out.append(Tile(start, xs[-1], ya, yb, mu_run))
    return out
