"""The paper's flow rule (Eqs. 12-13) and the travel time, on fields with known answers."""

import math

import numpy as np
import pytest

from pierpath.ground.gridmap import GridMap
from planning import flowrule

STEPS = np.array([[1, 0], [1, 1], [0, 1], [-1, 1], [-1, 0], [-1, -1], [0, -1], [1, -1]])


def uniform(u, v=0.0, n=5):
    return GridMap(np.zeros((n, n), bool), u=np.full((n, n), u), v=np.full((n, n), v))


def test_no_cell_is_strong_when_the_vehicle_is_faster():
    currents = np.tile([1.2, 0.0], (len(STEPS), 1))
    assert not flowrule.infeasible_steps(STEPS, currents, vmax=1.3).any()


def test_every_upstream_or_crossing_move_is_infeasible_in_a_current_faster_than_the_vehicle():
    currents = np.tile([1.5, 0.0], (len(STEPS), 1))
    bad = flowrule.infeasible_steps(STEPS, currents, vmax=1.3)
    # with the current (+x, ±45°) is allowed; across (±y) and against it is not
    assert bad.tolist() == [False, False, True, True, True, True, True, False]


def test_beta_is_the_angle_between_move_and_current():
    beta = flowrule.move_current_angles(np.array([[1, 1]]), np.array([[0.0, 2.0]]))
    assert beta[0] == pytest.approx(45.0)
    beta = flowrule.move_current_angles(np.array([[-1, 0]]), np.array([[math.cos(0.3),
                                                                         math.sin(0.3)]]))
    assert beta[0] == pytest.approx(180 - math.degrees(0.3))


def test_a_segment_is_judged_in_both_of_its_cells():
    gm = uniform(0.5)
    gm.u[2, 2] = 2.0                                   # one strong cell at (3, 3)
    path = np.array([[1, 3], [2, 3], [3, 3], [4, 3]])
    assert flowrule.infeasible_segments(gm, path, 1.3).tolist() == []     # downstream
    back = path[::-1]
    assert flowrule.infeasible_segments(gm, back, 1.3).tolist() == [0, 1]  # into and out of it


def test_ground_speed_by_hand():
    # with the current: vmax + c; against: vmax - c; across: sqrt(vmax² - c²)
    e = np.array([[1, 0], [-1, 0], [0, 1]])
    c = np.tile([0.5, 0.0], (3, 1))
    g = flowrule.ground_speed(e, c, 1.3)
    np.testing.assert_allclose(g, [1.8, 0.8, math.sqrt(1.3**2 - 0.25)])
    assert np.isnan(flowrule.ground_speed(np.array([[-1, 0]]), np.array([[1.5, 0.0]]), 1.3))[0]


def test_travel_time_by_hand():
    gm = uniform(0.5)
    path = np.array([[1, 1], [2, 1], [3, 2]])
    # segment 1: 1 m at 1.8 m/s; segment 2: √2 m along (1,1)/√2, c·e = 0.5/√2
    ce = 0.5 / math.sqrt(2)
    g2 = ce + math.sqrt(1.3**2 - 0.25 + ce**2)
    assert flowrule.travel_time(gm, path, 1.3) == pytest.approx(1 / 1.8 + math.sqrt(2) / g2)
    assert flowrule.travel_time(uniform(1.5), path[::-1], 1.3) == math.inf


def test_a_current_straight_against_a_move_is_180_degrees_exactly():
    """The rule at a 180° threshold judges only moves straight against the current: the angle
    must come out 180 (arccos of the cosine gave 179.9999988° for a diagonal)."""
    for d, c in (([1, 1], [-0.3, -0.3]), ([1, 1, 0], [-1.3, -1.3, 0.0]),
                 ([1, -1, 1], [-0.7, 0.7, -0.7])):
        assert flowrule.move_current_angles(np.array([d]), np.array([c]))[0] == 180.0
        assert flowrule.infeasible_steps(np.array([d]), np.array([c]), 0.1, 180.0)[0]
    assert flowrule.move_current_angles(np.array([[1, 1]]), np.array([[0.3, 0.3]]))[0] == 0.0


@pytest.mark.parametrize("vmax", [1.0, 1.1, 1.3, 2.0])
def test_a_cross_current_of_exactly_vmax_cannot_be_crossed(vmax):
    """|c| = vmax straight across the move: no heading makes headway (rounding must not leave
    a ground speed of 1e-8 m/s and a travel time of years)."""
    k = vmax / math.sqrt(2)
    c = np.array([[k, -k]])
    assert np.isnan(flowrule.ground_speed(np.array([[1, 1]]), c, vmax))[0]
    # along x the vehicle cancels the current's −k across it and keeps k of its own speed,
    # plus the current's k along
    g = flowrule.ground_speed(np.array([[1, 0]]), c, vmax)[0]
    assert g == pytest.approx(2 * k)


def test_a_slow_vehicle_in_still_water_flies_at_its_own_speed():
    for vmax in (1e-3, 1e-9, 1e-14):
        g = flowrule.ground_speed(STEPS, np.zeros((len(STEPS), 2)), vmax)
        np.testing.assert_allclose(g, vmax)


def test_a_current_of_exactly_vmax_counts_though_its_norm_rounds_down():
    """|(−0.3, −0.72)| computes to 0.7799999999999999: against vmax 0.78 the paper's rule
    ("not less than the vehicle") must still forbid a move against it (red team)."""
    current = np.array([[-0.3, -0.72]])
    assert np.linalg.norm(current) < 0.78
    assert flowrule.infeasible_steps(np.array([[1, 1]]), current, 0.78).all()
    assert flowrule.infeasible_steps(np.array([[0, 0, 1]]), np.array([[-0.2, -0.28, -1.46]]),
                                     1.5).all()


def test_a_tiny_threshold_still_lets_a_move_with_the_current_through():
    """β = 0 (a move straight downstream) is never at or above a positive threshold, however
    small: the angle's slack shrinks with the threshold."""
    steps = np.array([[1, 0]])
    assert not flowrule.infeasible_steps(steps, np.array([[2.0, 0.0]]), 1.0, 1e-10).any()
    assert flowrule.infeasible_steps(steps, np.array([[-2.0, 0.0]]), 1.0, 1e-10).all()


def test_a_vmax_beyond_the_limit_is_one_clear_refusal():
    """vmax² overflowed the ground speed above ~1e154 m/s (a traceback); the config's limit
    100 m/s now holds for every caller."""
    from pierpath.ground.errors import UserError
    from planning.checks import MAX_VMAX, check_vmax

    assert check_vmax(MAX_VMAX) == MAX_VMAX
    with pytest.raises(UserError, match="above the limit 100 m/s"):
        check_vmax(1e200, name="--vmax")
