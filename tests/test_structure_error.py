"""The model-structure-error part of the default std (the delete-a-block jackknife), and fem's
coherence gate on process noise. The jackknife reduces
to the Cramer-Rao bound where the model is right and grows to the estimates' real spread where
the record holds a term the model lacks (Monte-Carlo truth)."""

import numpy as np
import pytest

from flightid.estimators import make_estimator
from flightid.estimators.least_squares import jackknife_covariance
from flightid.statistics import block_jackknife, block_starts, with_structure_error


def _regression(rng, n, drift):
    """y = b(t) x + noise with x in sixteen bursts at random times; b(t) = 2 + drift sin(2 pi t / n + phase)
    (drift 0: the model y = a + b x is right)."""
    t = np.arange(n)
    x = np.zeros(n)
    for c in rng.uniform(0.05, 0.95, 16) * n:
        x += np.exp(-0.5 * ((t - c) / (0.02 * n)) ** 2) * np.sin(0.3 * t)
    b = 2.0 + drift * np.sin(2 * np.pi * t / n + rng.uniform(0, 2 * np.pi))
    A = np.column_stack([np.ones(n), x])
    return A, b * x + 0.05 * rng.standard_normal(n)


def _honesty(drift, draws=200, n=800):
    rng = np.random.default_rng(7)
    starts = block_starts([n])
    z_plain, z_default, ratio = [], [], []
    for _ in range(draws):
        A, y = _regression(rng, n, drift)
        theta, *_ = np.linalg.lstsq(A, y, rcond=None)
        res = y - A @ theta
        plain = np.sqrt(res @ res / (n - 2) * np.linalg.inv(A.T @ A)[1, 1])
        jk = np.sqrt(jackknife_covariance(A, res, starts)[1, 1])
        z_plain.append((theta[1] - 2.0) / plain)
        z_default.append((theta[1] - 2.0) / with_structure_error(plain, jk, len(starts)))
        ratio.append(jk / plain)
    rms = lambda z: float(np.sqrt(np.mean(np.square(z))))
    return rms(z_plain), rms(z_default), float(np.median(ratio))


def test_jackknife_is_the_plain_bound_where_the_model_is_right():
    plain, default, ratio = _honesty(drift=0.0)
    assert 0.85 < plain < 1.15
    assert 0.75 < default < 1.1          # the jackknife's own scatter widens a little, never much
    assert 0.8 < ratio < 1.3


def test_jackknife_grows_with_an_unmodelled_time_varying_term():
    plain, default, ratio = _honesty(drift=0.3)
    assert plain > 4.0                   # the bound alone: far too small
    assert 0.7 < default < 1.5           # the jackknife: the spread the drift makes
    assert ratio > 4.0


def test_one_step_jackknife_is_exact_for_least_squares():
    rng = np.random.default_rng(1)
    A, y = _regression(rng, 400, 0.2)
    theta, *_ = np.linalg.lstsq(A, y, rcond=None)
    starts = block_starts([len(y)])
    ends = np.r_[starts[1:], len(y)]
    moves = []
    for a, b in zip(starts, ends):
        keep = np.ones(len(y), bool)
        keep[a:b] = False
        moves.append(np.linalg.lstsq(A[keep], y[keep], rcond=None)[0] - theta)
    moves = np.array(moves) - np.mean(moves, axis=0)
    exact = (len(moves) - 1) / len(moves) * moves.T @ moves
    np.testing.assert_allclose(jackknife_covariance(A, y - A @ theta, starts), exact, rtol=1e-8)
    G = np.add.reduceat(A * (y - A @ theta)[:, None], starts, axis=0)
    Fb = np.add.reduceat(A[:, :, None] * A[:, None, :], starts, axis=0)
    np.testing.assert_allclose(block_jackknife(A.T @ A, G, Fb), exact, rtol=1e-8)


def test_block_starts_per_record():
    assert block_starts([100, 50], 5).tolist() == [0, 20, 40, 60, 80, 100, 110, 120, 130, 140]
    assert block_starts([8], 10).tolist() == [0, 4]      # a short record: blocks of 4 samples at least


def test_estimators_state_the_jackknife():
    from flightid.report.tables import std_kind
    from flightid.simulation.independent import lateral as g
    from flightid.noise import add_noise

    da, dr = g.multistep(unit=0.6, amplitude=0.035), g.multistep(unit=0.6, amplitude=0.035, start=7.0)
    rec = add_noise(g.independent_record(g.default_aircraft(), g.default_derivatives(), lambda t: (da(t), dr(t)),
                                         duration=14.0), 2.0, 3)
    est = make_estimator("oem", axis="lateral").fit(rec)
    d = est.diagnostics
    assert "block_jackknife" in d["std_source"]
    for p, jk in d["jackknife_std"].items():
        assert est.std(p) >= d["cramer_rao_std"][p] * (1 - 1e-12)
        bound = max(d["cramer_rao_std"][p], d["colored_residual_std"][p])
        assert est.std(p) == pytest.approx(jk if jk > 1.3 * bound else bound)  # the jackknife's where significantly wider
    assert "jackknife" in std_kind(est)[0]
    assert "jackknife" not in std_kind(make_estimator("oem", axis="lateral", jackknife_blocks=0).fit(rec))[0]
    ls = make_estimator("ls", axis="lateral").fit(rec)
    assert "jackknife" in ls.diagnostics["standard_errors"]["kind"] and "jackknife" in std_kind(ls)[0]
    off = make_estimator("ls", axis="lateral", jackknife_blocks=0).fit(rec)
    assert "jackknife" not in std_kind(off)[0]
    with pytest.raises(Exception, match="jackknife_blocks must be an integer"):
        make_estimator("oem", jackknife_blocks=-1).fit(rec)


def test_process_noise_needs_residuals_that_move_together():
    """fem keeps process noise only where the output-error residuals share a common component:
    independent (coloured) sensor noise on m outputs puts about 1/m of their correlation in the
    largest eigenvalue, a disturbance through the dynamics most of it."""
    from flightid.estimators.filter_error import _coherent
    from flightid.estimators.output_error import _coherence

    class Problem:  # the two attributes _coherence reads
        out_names = ["V", "alpha", "q", "theta", "ax", "az", "qdot", "h"]
        mask = np.ones((3000, 8), dtype=bool)

    rng = np.random.default_rng(2)
    from scipy.signal import lfilter

    own = lfilter([1.0], [1.0, -0.9], rng.standard_normal((3000, 8)), axis=0)       # each sensor's own colour
    common = lfilter([1.0], [1.0, -0.98], rng.standard_normal(3000))[:, None] * rng.uniform(1, 2, 8)
    independent, disturbed = _coherence(Problem, own), _coherence(Problem, own + 2 * common)
    assert independent["outputs"] == 7                                              # h left out
    assert independent["first_component_share"] < 0.25 and not _coherent({"residual_coherence": independent})["coherent"]
    assert disturbed["first_component_share"] > 0.5 and _coherent({"residual_coherence": disturbed})["coherent"]
