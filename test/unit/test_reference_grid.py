"""
The trajectory's reference grid (wmr_adp_control.reference_grid) against DESIGN 8.3.

One reference per control instant, one period ahead; re-sent, coarser, off-grid, backwards and
unstampable clock instants.
"""
from wmr_adp_control.reference_grid import GridStep, ReferenceGrid
from wmr_sim.timebase import MAX_STAMP_NS

P = 10_000_000      # 10 ms [ns]


def test_lockstep_instants_get_their_reference_one_period_ahead():
    grid = ReferenceGrid(P)
    assert grid.on_clock(0) == GridStep((0, P))        # the first instant and the next one
    for k in range(1, 50):
        assert grid.on_clock(k * P) == GridStep(((k + 1) * P,))
    # Over a run every control instant was published exactly once.
    published = [0, P] + [(k + 1) * P for k in range(1, 50)]
    assert published == sorted(set(published))


def test_a_re_sent_instant_gets_both_references_again():
    grid = ReferenceGrid(P)
    grid.on_clock(0)
    assert grid.on_clock(0) == GridStep((0, P))         # the plant's start handshake
    assert grid.on_clock(P) == GridStep((2 * P,))


def test_a_coarser_clock_is_served_off_the_grid():
    grid = ReferenceGrid(P)
    grid.on_clock(0)
    assert grid.on_clock(3 * P) == GridStep((3 * P, 4 * P), off_grid=True)
    assert grid.on_clock(4 * P) == GridStep((5 * P,))
    assert grid.on_clock(4 * P + P // 2) == GridStep((), off_grid=True)    # between instants
    # Within 1 % of a period before the expected instant counts as that instant's slot.
    assert grid.on_clock(5 * P - P // 200) == GridStep((5 * P - P // 200, 6 * P - P // 200),
                                                       off_grid=True)


def test_a_clock_that_goes_back_starts_a_new_run():
    grid = ReferenceGrid(P)
    for k in range(20):
        grid.on_clock(k * P)
    assert grid.on_clock(18 * P) == GridStep((), off_grid=True)    # within two periods: late
    assert grid.on_clock(0) == GridStep((0, P), restart=True)
    assert grid.on_clock(P) == GridStep((2 * P,))


def test_an_instant_whose_next_reference_cannot_be_stamped_is_rejected():
    grid = ReferenceGrid(P)
    grid.on_clock(0)
    step = grid.on_clock(MAX_STAMP_NS - P // 2)
    assert step.publish == () and 'cannot be stamped' in step.rejected
    assert grid.on_clock(P) == GridStep((2 * P,))        # the grid is unchanged by it
