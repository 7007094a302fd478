"""The objective terms: eqs. (1)-(3) on [0, 1] scales, never-observed fields first."""

import numpy as np

from tasched_ros.core.model import FieldHistory, Horizon, Visibility
from tasched_ros.core.planning import scoring
from tasched_ros.core.sky.visibility import mean_over_visible


def test_priority_scaled_by_feedback_weight():
    p = scoring.priority_term(np.array([1.0, 2.0, 4.0]), np.array([1.0, 3.0, 1.0]))
    np.testing.assert_allclose(p, [1 / 6, 1.0, 4 / 6])
    assert not scoring.priority_term(np.zeros(3), np.ones(3)).any()


def test_length_is_visible_fraction():
    np.testing.assert_allclose(scoring.length_term(np.array([6, 3, 1]), 6), [1.0, 0.5, 1 / 6])


def history(count, total_s, last_end):
    ids = np.arange(len(count))
    return FieldHistory(ids, np.array(count), np.array(total_s, float), np.array(last_end, float))


def test_uniformity_follows_eq3_in_hours():
    # f = 1, T = 1 h, observed 1 h before the block: s = rho; rho = 1 -> 0.5, rho = 3 -> 0.75
    h = history([1, 2], [3600.0, 7200.0], [0.0, 0.0])
    t_c = np.array([3600.0, 7200.0])
    u1 = scoring.uniformity_term(h, t_c, rho=1.0)
    np.testing.assert_allclose(u1[0], [0.5, 2 / 3])
    np.testing.assert_allclose(u1[1], [0.2, 1 / 3])  # f*T = 4 h: s = 0.25, 0.5
    np.testing.assert_allclose(scoring.uniformity_term(h, t_c, rho=3.0)[0], [0.75, 6 / 7])


def test_median_scale_centres_the_squash_on_the_observed_fields():
    # eq. 3 at the first block (t = 10 h): s = rho * 10 / (f T) = 10, 2.5, 0.625 (rho = 1)
    h = history([0, 1, 2, 4], [0.0, 3600.0, 7200.0, 14400.0], [np.nan, 0.0, 0.0, 0.0])
    t_c = np.array([36000.0, 72000.0])
    u = scoring.uniformity_term(h, t_c, rho=1.0, scale="median")
    assert u[0, 0] == 1.0 and u[0, 1] == 1.0  # never observed: still first
    np.testing.assert_allclose(u[1:, 0], [10 / 12.5, 0.5, 0.625 / 3.125])  # median 2.5 -> 0.5
    np.testing.assert_allclose(u[2, 1], 5.0 / 7.5)  # the centre stays that of the first block
    # rho cancels: the same order and values at any rho, where the fixed centre saturates
    np.testing.assert_allclose(scoring.uniformity_term(h, t_c, rho=100.0, scale="median"), u)
    fixed = scoring.uniformity_term(h, t_c, rho=100.0)
    assert fixed[1:, 0].min() > 0.98  # fixed centre: every observed field near 1


def test_never_observed_beats_every_observed_field():
    h = history([0, 1, 5], [0.0, 30.0, 150.0], [np.nan, -1e9, 0.0])  # one field long forgotten
    u = scoring.uniformity_term(h, np.array([100.0]), rho=1.0)
    assert u[0, 0] == 1.0
    assert 0.99 < u[1, 0] < 1.0 and u[2, 0] < u[1, 0]


def test_last_observation_after_block_start_scores_zero():
    u = scoring.uniformity_term(history([1], [60.0], [500.0]), np.array([100.0]), rho=1.0)
    assert u[0, 0] == 0.0


def test_repeat_penalty_is_concave_and_bounded():
    d = scoring.repeat_penalty(6, 2.0)
    assert d[0] == 0.0
    assert np.all(np.diff(d) < 0) and np.all(d > -2.0)


def test_airmass_term_is_mean_inverse_airmass_of_the_visible_slots():
    horizon = Horizon(start=0.0, duration_s=3600.0)  # two blocks of six slots
    altitude = np.full((1, 2, 12), np.nan)  # NaN where not visible: never read
    altitude[0, 0, :6] = [90, 90, 30, 30, 30, 30]
    altitude[0, 1, 6:] = 30.0
    mask = ~np.isnan(altitude)
    mask[0, 0, 5] = False  # a visible altitude outside the mask is not counted either
    altitude[0, 0, 5] = 90.0
    inv_airmass = mean_over_visible(np.sin(np.radians(altitude)), mask, 6)
    assert inv_airmass.shape == (1, 2, 2) and inv_airmass[0, 0, 1] == inv_airmass[0, 1, 0] == 0
    vis = Visibility(horizon, ("s",), np.array([1, 2]), mask, inv_airmass, mask.any(axis=1))
    term = scoring.airmass_term(vis, np.array([0, 0]), np.array([0, 1]), np.array([0, 1]))
    np.testing.assert_allclose(term, [(1 + 1 + 0.5 * 3) / 5, 0.5], rtol=1e-6)
