"""fdee's model-structure-error std: the deleted-block transforms are exact (X - X_b is the
transform of the record with block b's samples set to the record's mean, and the closed-form
refits equal refits from those transforms), and the jackknife widens the std to the estimates'
real spread where the record holds a coefficient that drifts (Monte-Carlo truth), while it
stays at the bound where the model is right."""

import numpy as np
import pytest

from flightid.errors import FlightIDError
from flightid.estimators.frequency_domain import (FrequencyEquationError, block_transforms, complex_least_squares,
                                                  correlated_lags, deleted_block_covariance, fourier_transform,
                                                  frequency_grid)
from flightid.noise import add_noise
from flightid.report.tables import std_kind
from flightid.statistics import block_starts, with_structure_error

DT = 0.04
GRID = frequency_grid()


def _record(rng, n, drift):
    """t, and the columns (x, y) of y = b(t) x + noise, x in sixteen bursts of a 1.2 Hz sine at
    random times, b(t) = 2 + drift sin(2 pi t / T + phase) (drift 0: the model y = b x is right)."""
    k = np.arange(n)
    x = np.zeros(n)
    for c in rng.uniform(0.05, 0.95, 16) * n:
        x += np.exp(-0.5 * ((k - c) / (0.02 * n)) ** 2) * np.sin(0.3 * k)
    b = 2.0 + drift * np.sin(2 * np.pi * k / n + rng.uniform(0, 2 * np.pi))
    return k * DT, np.column_stack([x, b * x + 0.05 * rng.standard_normal(n)])


def _fit(t, data):
    starts = block_starts([len(t)])
    F, Fb = fourier_transform(t, data, GRID), block_transforms(t, data, GRID, starts)
    s = complex_least_squares([(F[:, :1], F[:, 1], correlated_lags(t[-1] - t[0] + DT, GRID))],
                              [(Fb[:, :, :1], Fb[:, :, 1])])
    bound = max(s["std_plain"][0], s["std_colored"][0])
    return s["theta"][0], bound, s["std_jackknife"][0], len(starts)


def test_deleted_block_transforms_and_refits_are_exact():
    rng = np.random.default_rng(3)
    t, data = _record(rng, 500, 0.3)
    starts = block_starts([len(t)])
    ends = np.r_[starts[1:], len(t)]
    F, Fb = fourier_transform(t, data, GRID), block_transforms(t, data, GRID, starts)
    np.testing.assert_allclose(Fb.sum(axis=0), F, rtol=1e-10, atol=1e-12)
    thetas = []
    for b, (lo, hi) in enumerate(zip(starts, ends)):
        deleted = data.copy()
        deleted[lo:hi] = data.mean(axis=0)          # the block's samples out, at the record's mean
        kernel = np.exp(np.outer(-2j * np.pi * GRID, t - t[0]))
        again = DT * kernel @ (deleted - data.mean(axis=0))
        np.testing.assert_allclose(F - Fb[b], again, rtol=1e-10, atol=1e-12)
        A = np.concatenate([again[:, 0].real, again[:, 0].imag])[:, None]
        thetas.append(np.linalg.lstsq(A, np.concatenate([again[:, 1].real, again[:, 1].imag]), rcond=None)[0])
    moves = np.array(thetas) - np.mean(thetas, axis=0)
    exact = (len(moves) - 1) / len(moves) * moves.T @ moves
    A = np.stack([F[:, :1].real, F[:, :1].imag], axis=1)
    Ab = np.stack([Fb[:, :, :1].real, Fb[:, :, :1].imag], axis=2)
    bb = np.stack([Fb[:, :, 1].real, Fb[:, :, 1].imag], axis=2)
    got = deleted_block_covariance(A, np.stack([F[:, 1].real, F[:, 1].imag], axis=1), Ab, bb)
    np.testing.assert_allclose(got, exact, rtol=1e-8)


def _honesty(drift, draws=60, n=800):
    rng = np.random.default_rng(11)
    z_bound, z_default, ratio = [], [], []
    for _ in range(draws):
        theta, bound, jk, blocks = _fit(*_record(rng, n, drift))
        z_bound.append((theta - 2.0) / bound)
        z_default.append((theta - 2.0) / with_structure_error(bound, jk, blocks))
        ratio.append(jk / bound)
    rms = lambda z: float(np.sqrt(np.mean(np.square(z))))
    return rms(z_bound), rms(z_default), float(np.median(ratio))


def test_jackknife_widens_fdee_on_a_drifting_coefficient():
    bound, default, ratio = _honesty(drift=0.3)
    assert bound > 3.0                   # the bound alone: far too small (measured 4.8)
    assert 0.7 < default < 1.6           # the jackknife: the spread the drift makes (measured 1.46)
    assert ratio > 3.0


def test_jackknife_keeps_fdee_at_the_bound_where_the_model_is_right():
    bound, default, ratio = _honesty(drift=0.0)
    assert 0.75 < bound < 1.25
    assert 0.7 < default < 1.2
    assert 0.7 < ratio < 1.4


@pytest.fixture(scope="module")
def multisine_noisy(independent_record):
    """The conftest's TestJet record, 2 % noise."""
    return add_noise(independent_record, 2.0, 7)


def test_fdee_states_the_jackknife_and_applies_the_rule(multisine_noisy):
    est = FrequencyEquationError().fit(multisine_noisy)
    se = est.diagnostics["standard_errors"]
    assert "jackknife" in se["kind"] and "jackknife" in std_kind(est)[0]
    for p, jk in se["jackknife"].items():
        bound = max(se["plain"][p], se["colored"][p])
        assert est.std(p) == pytest.approx(with_structure_error(bound, jk, 16))
    off = FrequencyEquationError(jackknife_blocks=0).fit(multisine_noisy)
    assert "jackknife" not in std_kind(off)[0] and "jackknife" not in off.diagnostics["standard_errors"]
    for p in se["plain"]:                # the estimate itself is unchanged (its transforms summed from the blocks)
        assert off.value(p) == pytest.approx(est.value(p), rel=1e-9, abs=1e-12)
    with pytest.raises(FlightIDError, match="jackknife_blocks"):
        FrequencyEquationError(jackknife_blocks=-1).fit(multisine_noisy)
