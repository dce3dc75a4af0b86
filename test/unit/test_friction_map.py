"""
The floor's friction tiles (wmr_sim.friction_map, DESIGN 24.2) against geometry.

Oracles, on generated floors (hypothesis, derandomised) and on cases worked by hand:

* the tiles lie inside the floor, have positive area, overlap nowhere (pairwise intersection
  area zero) and their areas add up to the floor's: they tile it exactly;
* a random point of the floor (off the measure-zero seams) lies inside exactly one tile,
  whose mu is the friction there by an independent reading of the map (the last patch that
  contains the point, else the floor) and by ``friction_at``;
* random points inside each tile all read the tile's mu: one friction per tile;
* overlapping patches: the later one wins; a patch outside the floor is dropped and one across
  its edge clipped; one patch inside the floor gives the five tiles the docstring promises.
"""
import math

from hypothesis import given, HealthCheck, settings
from hypothesis import strategies as st
import pytest

from wmr_sim.friction_map import friction_at, Patch, Tile, tiles


def _reference_mu(x, y, floor_mu, patches):
    """Friction at ``(x, y)`` read independently: the last patch containing it wins."""
    for p in reversed(patches):
        if p.x_min <= x <= p.x_max and p.y_min <= y <= p.y_max:
            return p.mu
    return floor_mu


def _area(t):
    return (t.x_max - t.x_min) * (t.y_max - t.y_min)


def _overlap(s, t):
    dx = min(s.x_max, t.x_max) - max(s.x_min, t.x_min)
    dy = min(s.y_max, t.y_max) - max(s.y_min, t.y_min)
    return max(dx, 0.0) * max(dy, 0.0)


def _strictly_inside(t, x, y):
    return t.x_min < x < t.x_max and t.y_min < y < t.y_max


def _on_a_seam(tile_list, x, y):
    return any(x in (t.x_min, t.x_max) or y in (t.y_min, t.y_max) for t in tile_list)


@st.composite
def _interval(draw, lo, hi, min_width):
    a = draw(st.floats(lo, hi - min_width, allow_nan=False))
    b = draw(st.floats(min(a + min_width, hi), hi, allow_nan=False))
    return a, b


@st.composite
def _floor(draw):
    """Return an extent, a floor mu and up to six patches, some across or outside the edge."""
    x0, x1 = draw(_interval(-30.0, 30.0, 0.5))
    y0, y1 = draw(_interval(-30.0, 30.0, 0.5))
    mus = st.one_of(st.sampled_from([0.0, 0.03, 0.3, 0.9]), st.floats(0.0, 5.0))
    patches = []
    for _ in range(draw(st.integers(0, 6))):
        px = draw(_interval(-40.0, 40.0, 1e-3))
        py = draw(_interval(-40.0, 40.0, 1e-3))
        patches.append(Patch(px[0], px[1], py[0], py[1], draw(mus)))
    return (x0, x1, y0, y1), draw(mus), patches


def _settings(n):
    return settings(max_examples=n, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow])


@_settings(300)
@given(_floor())
def test_the_tiles_cover_the_floor_exactly_without_overlap(floor):
    extent, floor_mu, patches = floor
    x0, x1, y0, y1 = extent
    out = tiles(extent, floor_mu, patches)
    assert out and all(isinstance(t, Tile) for t in out)
    for t in out:
        assert x0 <= t.x_min < t.x_max <= x1 and y0 <= t.y_min < t.y_max <= y1
    for i, s in enumerate(out):
        for t in out[i + 1:]:
            assert _overlap(s, t) == 0.0, (s, t)
    # Equal up to the rounding of the cut coordinates' differences (far below 1e-9).
    assert math.fsum(map(_area, out)) == pytest.approx((x1 - x0) * (y1 - y0), rel=1e-9)


@_settings(200)
@given(_floor(), st.randoms(use_true_random=False))
def test_a_point_lies_in_one_tile_of_the_maps_friction(floor, rnd):
    extent, floor_mu, patches = floor
    x0, x1, y0, y1 = extent
    out = tiles(extent, floor_mu, patches)
    for _ in range(50):
        x, y = rnd.uniform(x0, x1), rnd.uniform(y0, y1)
        if _on_a_seam(out, x, y):
            continue                        # measure zero: two tiles share it
        holding = [t for t in out if _strictly_inside(t, x, y)]
        assert len(holding) == 1, (x, y, holding)
        assert holding[0].mu == _reference_mu(x, y, floor_mu, patches)
        assert holding[0].mu == friction_at(x, y, floor_mu, patches)


@_settings(200)
@given(_floor(), st.randoms(use_true_random=False))
def test_each_tile_has_one_friction(floor, rnd):
    extent, floor_mu, patches = floor
    for t in tiles(extent, floor_mu, patches):
        for _ in range(8):
            x, y = rnd.uniform(t.x_min, t.x_max), rnd.uniform(t.y_min, t.y_max)
            if not _strictly_inside(t, x, y):
                continue
            assert t.mu == _reference_mu(x, y, floor_mu, patches) == friction_at(
                x, y, floor_mu, patches), (t, x, y)


def _tile_at(out, x, y):
    (t,) = [t for t in out if _strictly_inside(t, x, y)]
    return t


def test_overlapping_patches_the_later_wins():
    extent = (-10.0, 10.0, -10.0, 10.0)
    a, b = Patch(0.0, 4.0, 0.0, 4.0, 0.1), Patch(2.0, 6.0, 2.0, 6.0, 0.5)
    for order, winner, loser in (((a, b), 0.5, 0.1), ((b, a), 0.1, 0.5)):
        out = tiles(extent, 0.9, order)
        assert _tile_at(out, 3.0, 3.0).mu == winner             # in both patches
        assert friction_at(3.0, 3.0, 0.9, order) == winner
        assert _tile_at(out, 1.0, 1.0).mu == 0.1                # only in a
        assert _tile_at(out, 5.0, 5.0).mu == 0.5                # only in b
        assert _tile_at(out, -5.0, 8.0).mu == 0.9               # in neither
        # The later patch keeps its 4 x 4 m; the earlier loses the 2 x 2 m overlap.
        assert math.fsum(_area(t) for t in out if t.mu == winner) == pytest.approx(16.0)
        assert math.fsum(_area(t) for t in out if t.mu == loser) == pytest.approx(12.0)


def test_a_patch_outside_the_floor_is_dropped_and_one_across_its_edge_clipped():
    extent = (-10.0, 10.0, -5.0, 5.0)
    assert tiles(extent, 0.7, [Patch(11.0, 15.0, -1.0, 1.0, 0.1)]) == [
        Tile(-10.0, 10.0, -5.0, 5.0, 0.7)]
    assert tiles(extent, 0.7, [Patch(-3.0, 3.0, 5.0, 8.0, 0.1)]) == [     # touches the edge
        Tile(-10.0, 10.0, -5.0, 5.0, 0.7)]
    out = tiles(extent, 0.7, [Patch(6.0, 15.0, -1.0, 1.0, 0.1)])
    (patch,) = [t for t in out if t.mu == 0.1]
    assert patch == Tile(6.0, 10.0, -1.0, 1.0, 0.1)
    assert math.fsum(map(_area, out)) == pytest.approx(200.0)
    # A patch larger than the floor covers all of it.
    assert tiles(extent, 0.7, [Patch(-50.0, 50.0, -50.0, 50.0, 0.2)]) == [
        Tile(-10.0, 10.0, -5.0, 5.0, 0.2)]


def test_one_patch_inside_the_floor_gives_five_tiles():
    out = tiles((-20.0, 20.0, -20.0, 20.0), 0.9, [Patch(1.0, 3.0, -1.0, 1.0, 0.03)])
    assert len(out) == 5
    assert [t for t in out if t.mu == 0.03] == [Tile(1.0, 3.0, -1.0, 1.0, 0.03)]
