"""The URANS reference's signal analysis (cfd.openfoam.urans), on synthetic signals: force
normalisation, period detection, whole-period windows (no OpenFOAM needed)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cfd.geometry import single_pier
from cfd.openfoam import urans


def test_force_coefficients_normalise_by_dynamic_pressure_diameter_and_span():
    # a 2 m pier in a 1 m slab at 1.2 m/s: q D s = 0.5 * 1.44 * 2 * 1 = 1.44 (kinematic, rho 1)
    force = np.array([[0.72, -0.144, 5.0]])
    np.testing.assert_allclose(urans.force_coefficients(force, 1.2, 2.0, 1.0), [[0.5, -0.1]])
    # twice the span carries twice the force for the same coefficient
    np.testing.assert_allclose(urans.force_coefficients(2 * force, 1.2, 2.0, 2.0), [[0.5, -0.1]])


@settings(max_examples=30, deadline=None)
@given(period=st.floats(2.0, 9.0), phase=st.floats(0.0, 6.28), n=st.integers(1, 6))
def test_up_crossings_find_the_period_and_the_window_spans_whole_periods(period, phase, n):
    t = np.linspace(0.0, 80.0, 40001)
    v = 0.3 + np.sin(2 * np.pi * t / period + phase)
    tc = urans.up_crossings(t, v, 10.0)
    np.testing.assert_allclose(np.diff(tc), period, rtol=1e-3)
    t_s, t_e, k = urans.whole_periods(tc, n)
    assert k == n
    assert (t_e - t_s) / period == pytest.approx(n, rel=1e-3)
    assert t_e == tc[-1]                      # the last periods, the most developed ones


def test_whole_periods_refuses_too_few_crossings():
    assert urans.whole_periods(np.array([1.0, 2.0, 3.0]), 3) is None
    assert urans.whole_periods(np.array([1.0, 2.0, 3.0]), 2) == (1.0, 3.0, 2)


def test_shedding_statistics_of_a_known_signal():
    d, u, period = 2.0, 1.2, 6.0                   # St = D / (P U) = 0.2777...
    t = np.linspace(0.0, 60.0, 60001)
    v = np.sin(2 * np.pi * t / period)
    amp = np.where(t < 30, 0.4, 0.2)                 # the lift halves half way
    coeffs = np.column_stack([0.5 + 0.05 * np.sin(4 * np.pi * t / period),
                              amp * np.sin(2 * np.pi * t / period)])
    tc = urans.up_crossings(t, v, 0.0)
    t_s, t_e, _ = urans.whole_periods(tc, len(tc) - 1)
    s = urans.shedding_statistics(tc, t, coeffs, t_s, t_e, d, u)
    assert s["strouhal"] == pytest.approx(d / (period * u), rel=1e-3)
    assert s["cd_mean"] == pytest.approx(0.5, abs=1e-3)
    assert s["cl_amplitude_first_period"] == pytest.approx(0.4, rel=1e-3)
    assert s["cl_amplitude_last_period"] == pytest.approx(0.2, rel=1e-3)
    assert s["cl_amplitude_first_quarter"] == pytest.approx(0.4, rel=1e-3)
    assert s["cl_amplitude_last_quarter"] == pytest.approx(0.2, rel=1e-3)
    # time-weighted: a non-uniform sampling of the same signal gives the same mean
    tt = np.sort(np.r_[t[::7], t[t > 40]])
    s2 = urans.shedding_statistics(tc, tt,
                                   np.column_stack([np.interp(tt, t, coeffs[:, 0]),
                                                    np.interp(tt, t, coeffs[:, 1])]),
                                   t_s, t_e, d, u)
    assert s2["cd_mean"] == pytest.approx(0.5, abs=2e-3)


def test_inlet_turbulence_of_the_setup_has_the_asked_viscosity_ratio():
    dom = single_pier(inlet_speed=1.2)
    k, w = urans.Setup(intensity=0.05, viscosity_ratio=10.0).inlet(dom, 1e-6)
    assert k == pytest.approx(1.5 * (0.05 * 1.2) ** 2)
    assert k / w / 1e-6 == pytest.approx(10.0)
    # the earlier mixing-length inlet: nu_t / nu in the thousands
    k0, w0 = urans.LEGACY.inlet(dom, 1e-6)
    assert k0 / w0 / 1e-6 > 1000
