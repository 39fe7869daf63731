"""Manoeuvre library: the input shapes, their timing and levels, and the paper's presets."""

from __future__ import annotations

import numpy as np
import pytest

from flightid.errors import FlightIDError
from flightid.manoeuvres import (DEG, ELEVATOR_PRESETS, PRESETS, Manoeuvre, combination, doublet, multistep, parse_pattern,
                                 preset, pulse, quasi_steady_stall, random_input, sinusoid, step)

A = 2.0 * DEG
FS = 1000.0
T = np.arange(0.0, 20.0, 1 / FS)


def level_at(sig, t):
    return float(sig(np.array([t]))[0])


def test_3211_timing_and_levels():
    sig = multistep("3-2-1-1", time_unit=0.7, amplitude=A, start=1.0)
    edges = [1.0, 3.1, 4.5, 5.2, 5.9]
    levels = [A, -A, A, -A]
    for lo, hi, lvl in zip(edges[:-1], edges[1:], levels):
        inside = (T > lo + 1e-6) & (T < hi - 1e-6)
        np.testing.assert_allclose(sig(T[inside]), lvl, atol=1e-15)
    assert np.all(sig(T[T < 1.0 - 1e-9]) == 0) and np.all(sig(T[T > 5.9 + 1e-9]) == 0)
    assert sig.end == pytest.approx(5.9)
    # the time at +A is 3+1 units, at -A 2+1 units
    assert np.sum(sig(T) > 0) / FS == pytest.approx(4 * 0.7, abs=2 / FS)
    assert np.sum(sig(T) < 0) / FS == pytest.approx(3 * 0.7, abs=2 / FS)


def test_any_pattern_time_unit_and_rise_time():
    assert parse_pattern("2-1-1") == [2, -1, 1]
    assert parse_pattern((3, 2, 1, 1)) == [3, -2, 1, -1]
    assert parse_pattern((2, -1, -1, 2)) == [2, -1, -1, 2]  # signed: kept as given
    sig = multistep((2, -1, -1, 2), time_unit=0.5, amplitude=1.0, start=0.0)
    for t, lvl in ((0.5, 1), (1.25, -1), (1.75, -1), (2.5, 1), (3.5, 0)):
        assert level_at(sig, t) == lvl
    ramp = multistep("3-2-1-1", 1.0, 1.0, start=0.0, rise_time=0.2)
    assert level_at(ramp, 0.1) == pytest.approx(0.5)       # halfway up the first edge
    assert level_at(ramp, 3.1) == pytest.approx(0.0)       # halfway from +1 to -1
    assert level_at(ramp, 7.1) == pytest.approx(-0.5)      # halfway back to rest
    assert ramp.end == pytest.approx(7.2)
    with pytest.raises(FlightIDError, match="3-2-1-1"):
        parse_pattern("3-two-1")
    with pytest.raises(FlightIDError):
        multistep("3-2-1-1", time_unit=0.0)


def test_doublet_pulse_step():
    d = doublet(width=1.5, amplitude=A, start=2.0)
    assert level_at(d, 2.5) == A and level_at(d, 4.0) == -A and level_at(d, 5.1) == 0 and level_at(d, 1.9) == 0
    assert d.end == pytest.approx(5.0)
    p = pulse(width=0.5, amplitude=-A, start=1.0)
    assert level_at(p, 1.25) == -A and level_at(p, 1.6) == 0 and level_at(p, 0.9) == 0
    s = step(amplitude=A, start=3.0)
    assert level_at(s, 2.99) == 0 and level_at(s, 3.0) == A and level_at(s, 19.0) == A
    assert not np.isfinite(s.end)


def test_sinusoid():
    s = sinusoid(amplitude=A, frequency_hz=0.25, start=2.0, cycles=3.0)
    assert s.end == pytest.approx(14.0)
    inside = (T >= 2.0) & (T <= 14.0)
    np.testing.assert_allclose(s(T[inside]), A * np.sin(2 * np.pi * 0.25 * (T[inside] - 2.0)), atol=1e-15)
    assert np.all(s(T[~inside]) == 0)
    assert np.max(s(T)) == pytest.approx(A, rel=1e-6)
    with pytest.raises(FlightIDError):
        sinusoid(frequency_hz=0.0)


def test_random_input_seeded_band_limited_std_amplitude():
    r1 = random_input(amplitude=A, bandwidth_hz=1.0, duration=30.0, start=1.0, seed=7)
    r2 = random_input(amplitude=A, bandwidth_hz=1.0, duration=30.0, start=1.0, seed=7)
    r3 = random_input(amplitude=A, bandwidth_hz=1.0, duration=30.0, start=1.0, seed=8)
    t = np.arange(0.0, 35.0, 0.01)
    x = r1(t)
    np.testing.assert_array_equal(x, r2(t))
    assert not np.allclose(x, r3(t))
    inside = (t >= 1.0) & (t <= 31.0)
    assert np.std(x[inside]) == pytest.approx(A, rel=0.05)
    assert np.all(x[t < 1.0] == 0) and np.all(x[t > 31.0] == 0)
    assert abs(x[np.searchsorted(t, 1.0)]) < 0.05 * A  # starts at rest: no jump
    # band-limited: almost no power above twice the bandwidth
    spec = np.abs(np.fft.rfft(x[inside])) ** 2
    f = np.fft.rfftfreq(inside.sum(), 0.01)
    assert spec[f > 2.0].sum() < 1e-3 * spec.sum()


def test_combination_with_delay():
    da = multistep("3-2-1-1", 0.7, A, 1.0)
    dr = doublet(1.0, A, 1.0)
    m = combination(da=da, dr=dr, rudder_delay=2.5)
    t = np.array([1.5, 3.0, 3.6, 4.6, 5.6])
    u = m.evaluate(t)
    np.testing.assert_array_equal(u["dr"], dr(t - 2.5))
    np.testing.assert_array_equal(u["da"], da(t))
    np.testing.assert_array_equal(u["de"], 0.0)
    assert m.dr.end == pytest.approx(3.0 + 2.5)
    assert m.duration == pytest.approx(max(da.end, 5.5) + 8.0)
    summed = (da + 0.5 * dr).delayed(1.0)
    np.testing.assert_allclose(summed(t), da(t - 1.0) + 0.5 * dr(t - 1.0))


def test_presets_exist_and_case_properties():
    assert PRESETS == tuple(f"case{i}" for i in range(1, 8))
    t = np.arange(0.0, 20.0, 0.01)
    ideal = multistep("3-2-1-1", 0.7, A, 1.0)(t)
    u = {c: preset(c).evaluate(t) for c in PRESETS}
    assert preset("5").name == "case5" and preset("CASE 5").name == "case5"
    with pytest.raises(FlightIDError, match="case1"):
        preset("case8")
    # case 1: 3-2-1-1 aileron, no rudder
    np.testing.assert_array_equal(u["case1"]["da"], ideal)
    assert np.all(u["case1"]["dr"] == 0)
    # case 2: arbitrarily varying aileron; case 3: sinusoidal aileron; no rudder
    assert np.std(u["case2"]["da"]) > 0.5 * DEG and np.all(u["case2"]["dr"] == 0)
    assert np.all(u["case3"]["dr"] == 0)
    da3 = u["case3"]["da"]
    assert np.max(da3) == pytest.approx(A, rel=1e-3) and np.min(da3) == pytest.approx(-A, rel=1e-3)
    # case 4: identical aileron and rudder, at once
    np.testing.assert_array_equal(u["case4"]["da"], u["case4"]["dr"])
    np.testing.assert_array_equal(u["case4"]["da"], ideal)
    # case 5: the same 3-2-1-1 on the rudder, starting 1 s after the aileron's ends
    da5, dr5 = u["case5"]["da"], u["case5"]["dr"]
    np.testing.assert_array_equal(da5, ideal)
    a_end = t[np.nonzero(da5)[0][-1]]
    r_start = t[np.nonzero(dr5)[0][0]]
    assert a_end == pytest.approx(5.9, abs=0.011) and r_start == pytest.approx(6.9, abs=0.011)
    assert r_start - a_end == pytest.approx(1.0, abs=0.02)
    edges = 6.9 + 0.7 * np.cumsum([0, 3, 2, 1, 1])
    off_edge = np.min(np.abs(t[:, None] - edges[None, :]), axis=1) > 1e-6  # float ties at the edges
    np.testing.assert_array_equal(dr5[off_edge], multistep("3-2-1-1", 0.7, A, 6.9)(t)[off_edge])
    assert t[-1] < preset("case5").duration + 1e-9 and preset("case5").duration >= 6.9 + 4.9 + 5
    # case 6: near-3-2-1-1 on both, almost simultaneous, correlated but not identical
    da6, dr6 = u["case6"]["da"], u["case6"]["dr"]
    first = [t[np.argmax(np.abs(x) > 0.05 * DEG)] for x in (da6, dr6)]
    assert abs(first[0] - first[1]) < 0.25
    assert np.corrcoef(da6, ideal)[0, 1] > 0.85 and np.corrcoef(dr6, ideal)[0, 1] > 0.75
    c = np.corrcoef(da6, dr6)[0, 1]
    assert 0.9 < c < 0.98, c
    assert np.max(np.abs(da6 - dr6)) > 0.2 * DEG
    # case 7: case 6 inputs, 5 % measurement noise
    np.testing.assert_array_equal(u["case7"]["da"], da6)
    np.testing.assert_array_equal(u["case7"]["dr"], dr6)
    assert preset("case7").noise_pct == 5.0
    assert all(preset(c).noise_pct == 0.0 for c in PRESETS[:6])


def test_manoeuvre_default_is_at_rest():
    m = Manoeuvre()
    u = m.evaluate(np.linspace(0, 10, 11))
    assert all(np.all(v == 0) for v in u.values())
    assert "case5" in preset("case5").describe()


def test_elevator_presets():
    """elv3211, elvdoublet, elvpulse: elevator only, trailing edge up (nose up) first, 1.5 deg;
    combined: the elevator 3-2-1-1, then the aileron's, then the rudder's, none overlapping."""
    t = np.arange(0.0, 60.0, 0.01)
    e = -1.5 * DEG
    u = {c: preset(c).evaluate(t) for c in ELEVATOR_PRESETS}
    assert {c: preset(c).name for c in ELEVATOR_PRESETS} == {c: c for c in ELEVATOR_PRESETS}
    assert preset("ELV 3211").name == "elv3211"
    for c in ("elv3211", "elvdoublet", "elvpulse"):
        assert np.all(u[c]["da"] == 0) and np.all(u[c]["dr"] == 0), c
        assert np.min(u[c]["de"]) == pytest.approx(e) and preset(c).noise_pct == 0.0
    np.testing.assert_array_equal(u["elv3211"]["de"], multistep("3-2-1-1", 0.7, e, 1.0)(t))
    assert level_at(preset("elv3211").de, 1.5) == e and level_at(preset("elv3211").de, 3.5) == -e
    assert level_at(preset("elvdoublet").de, 1.5) == e and level_at(preset("elvdoublet").de, 2.5) == -e
    assert preset("elvdoublet").de.end == pytest.approx(3.4)
    pulse_de = u["elvpulse"]["de"]
    assert np.sum(pulse_de != 0) * 0.01 == pytest.approx(2.0, abs=0.011) and np.max(pulse_de) == 0.0
    assert preset("elvpulse").duration == 60.0  # a phugoid period and more of free response
    c = u["combined"]
    np.testing.assert_array_equal(c["de"], u["elv3211"]["de"])
    busy = [t[np.nonzero(c[k])[0][[0, -1]]] for k in ("de", "da", "dr")]
    assert busy[0][1] < busy[1][0] and busy[1][1] < busy[2][0]  # one after the other
    assert np.max(c["da"]) == pytest.approx(2 * DEG) and np.max(c["dr"]) == pytest.approx(2 * DEG)
    assert preset("combined").duration >= busy[2][1] + 5.0
    with pytest.raises(FlightIDError, match="elvpulse"):
        preset("elv2")


def test_quasi_steady_stall_pull():
    """quasi_steady_stall(pull_deg): the default is the 'qstall' preset's input; another pull
    holds pull_deg at the top (after the 22 s ramp from 3 s), pushes to -0.3 pull_deg and comes
    back to trim; a pull that is not negative is a one-line FlightIDError."""
    t = np.arange(0.0, 45.0, 0.01)
    np.testing.assert_array_equal(quasi_steady_stall().evaluate(t)["de"], preset("qstall").evaluate(t)["de"])
    m = quasi_steady_stall(pull_deg=-5.0)
    assert m.duration == 45.0
    assert level_at(m.de, 26.0) == pytest.approx(-5.0 * DEG)  # the top: the ramp done, the recovery not begun
    assert level_at(m.de, 14.0) == pytest.approx(-2.5 * DEG)  # half-way up the ramp, between the 3-2-1-1s
    assert level_at(m.de, 32.0) == pytest.approx(1.5 * DEG)  # the push, 30 % beyond trim
    assert level_at(m.de, 40.0) == pytest.approx(0.0, abs=1e-12)
    for bad in (0.0, 3.0, float("nan")):
        with pytest.raises(FlightIDError, match="pull_deg must be negative") as err:
            quasi_steady_stall(pull_deg=bad)
        assert "\n" not in str(err.value)
