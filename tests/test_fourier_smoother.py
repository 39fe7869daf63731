"""The global Fourier smoother (SIDPAC's smoo) and stepwise regression's ``smoothing="fourier"`` (issue 22)."""

import numpy as np
import pandas as pd
import pytest

from flightid.cli import main
from flightid.estimators.fourier_smoother import smooth_fourier
from flightid.estimators.smoothers import smooth_savgol
from flightid.estimators.stepwise import _rss, eliminate_terms, exchange_terms
from flightid.estimators.structure import structure
from flightid.manoeuvres import preset
from flightid.models.model_file import contract_terms
from flightid.simulation import simulate

T = np.arange(0.0, 60.0, 0.04)  # a minute at 25 Hz
SIGMA = 4e-4


def _alpha_like(t):
    """A trim of 0.05 rad, two pulses of 0.6 s and 0.35 s and a slow oscillation (no noise)."""
    return (0.05 + 0.02 * np.exp(-((t - 8) / 0.6) ** 2) - 0.015 * np.exp(-((t - 12) / 0.35) ** 2)
            + 0.01 * np.exp(-((t - 30) / 3) ** 2) * np.sin(2 * np.pi * 0.05 * t))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_a_noisy_smooth_signal_is_recovered_and_its_square_kept(seed):
    true = _alpha_like(T)
    x = true + SIGMA * np.random.default_rng(seed).standard_normal(len(T))
    s, d = smooth_fourier(T, x, details=True)
    rms = np.sqrt(np.mean((s - true) ** 2))
    rms_savgol = np.sqrt(np.mean((smooth_savgol(T, x) - true) ** 2))
    assert rms < 0.40 * SIGMA and rms < rms_savgol  # about 0.33 sigma, the 0.4 s Savitzky-Golay 0.45
    assert abs(d["noise_std"] / SIGMA - 1.0) < 0.1 and 1.0 < d["cutoff_hz"] < 2.5
    excursion = lambda y: np.sum((y - 0.05) ** 2)  # what an alpha^2 regressor carries beyond the trim
    assert abs(excursion(s) / excursion(true) - 1.0) < 0.01  # the measured one is about 2 % high
    assert abs(np.max(np.abs(s - 0.05)) / np.max(np.abs(true - 0.05)) - 1.0) < 0.03


def test_the_trend_is_restored_and_pure_noise_is_cut_to_it():
    rng = np.random.default_rng(3)
    ramp = 1.0 + 0.5 * T / T[-1]
    s = smooth_fourier(T, ramp + 0.01 * rng.standard_normal(len(T)))
    assert np.max(np.abs(s - ramp)) < 0.01  # the line through the estimated end values, no noise passed
    assert abs(s[0] - 1.0) < 0.005 and abs(s[-1] - 1.5) < 0.005
    short = np.arange(10.0)
    assert np.array_equal(smooth_fourier(short, short), short)  # too short: as it is


def _extra(result) -> dict:
    lin = contract_terms(result.axis)
    return {c: [t for t in s.terms if t not in lin[c]] for c, s in result.coefficients.items()}


def _cli_report(rec, tmp_path, smoothing):
    """`flightid structure` on ``rec`` written to ``tmp_path`` with ``smoothing``: its report's text."""
    stem = tmp_path / "r"
    rec.write(stem)
    assert main(["structure", str(stem) + ".csv", "--axis", "longitudinal", "--smoothing", smoothing,
                 "-o", str(tmp_path / "out")]) == 0
    return (tmp_path / "out" / "structure.md").read_text()


def test_the_phugoid_has_no_extra_term_with_the_angles_fourier_smoothed(tmp_path):
    """The 60 s phugoid (JSBSim ATTAS as it is, 1 % noise): the noisy alpha's equation-error
    bias, which the channels as measured let into Cm as proxy terms, is gone; through the CLI."""
    rec = simulate(preset("elvpulse"), "jsbsim", noise_pct=1.0, seed=1)
    result = structure(rec, "longitudinal", smoothing="fourier")
    assert result.smoothed == {rec.name: ["alpha", "beta"]}
    assert _extra(result) == {"CL": [], "CD": [], "Cm": []}
    text = _cli_report(rec, tmp_path, "fourier-motion")
    assert "global Fourier smoother" in text and "alpha, beta, p, q, r" in text


def test_a_clean_record_is_not_fourier_smoothed():
    clean = simulate(preset("elv3211"), "jsbsim", noise_pct=0.0, nonlinear={"Cm_alpha2": -20.0})
    result = structure(clean, "longitudinal", smoothing="fourier")
    assert result.smoothed == {}
    assert _extra(result) == {"CL": [], "CD": [], "Cm": ["alpha2"]}


def test_the_exchange_replaces_a_collinear_square_by_the_true_cube():
    """A constructed regression: x over 0.075-0.09 (alpha on a phugoid), y = -200 x^3 + 0.3 x +
    noise; the model (x, x^2) is replaced by (x, x^3), whose residual sum of squares is the
    lower; a linear term and a held-in one are never replaced."""
    rng = np.random.default_rng(3)
    x = 0.0825 + 0.0075 * np.sin(2 * np.pi * 0.05 * T) + 0.002 * rng.standard_normal(len(T))
    y = -200.0 * x ** 3 + 0.3 * x + 1e-4 * rng.standard_normal(len(T))
    X = pd.DataFrame({"alpha": x, "alpha2": x ** 2, "alpha**3": x ** 3, "q": rng.standard_normal(len(T))})
    terms, swaps = exchange_terms(X, y, ("alpha", "alpha2"), (), {}, "longitudinal")
    assert terms == ("alpha", "alpha**3") and swaps == {"alpha2": "alpha**3"}
    assert _rss(X[["alpha", "alpha**3"]].to_numpy(), y) < 0.9 * _rss(X[["alpha", "alpha2"]].to_numpy(), y)
    assert exchange_terms(X, y, ("alpha", "alpha2"), ("alpha2",), {}, "longitudinal")[0] == ("alpha", "alpha2")
    assert exchange_terms(X, y, ("alpha", "alpha2"), (), {"alpha**3": "left out"}, "longitudinal")[1] == {}


def test_fourier_exchange_finds_the_cube_the_smoothed_search_takes_for_the_square(tmp_path):
    """The 60 s phugoid with Cm += -200 alpha^3 (JSBSim, 1 % noise, seed 2): the search on the
    Fourier-smoothed alpha keeps alpha^2; the exchange on the measured alpha puts alpha^3 back;
    the report says so. (Its refitted value is not asserted: over alpha 4.5-5.3 deg alpha^3 is
    nearly collinear with alpha and the equation error on the measured alpha is biased.)"""
    rec = simulate(preset("elvpulse"), "jsbsim", noise_pct=1.0, seed=2, nonlinear={"Cm_alpha3": -200.0})
    assert _extra(structure(rec, "longitudinal", smoothing="fourier"))["Cm"] == ["alpha2"]
    result = structure(rec, "longitudinal", smoothing="fourier-exchange")
    assert _extra(result) == {"CL": [], "CD": [], "Cm": ["alpha**3"]}
    assert result.coefficients["Cm"].details["exchanged"] == {"alpha2": "alpha**3"}
    text = _cli_report(rec, tmp_path, "fourier-exchange")
    assert "Cm alpha2 by alpha**3" in text and "global Fourier smoother" in text


def test_the_elimination_drops_a_term_that_does_not_lower_the_measured_pse():
    """y = 0.3 x + noise with a kept x^3 of no effect and an unrelated q: both dropped (each
    lowers the SSE by about one noise variance, far less than the PSE's sigma_max^2 penalty);
    a held-in term stays; the true term of a y = -200 x^3 record stays."""
    rng = np.random.default_rng(4)
    x = 0.0825 + 0.0075 * np.sin(2 * np.pi * 0.05 * T)
    X = pd.DataFrame({"alpha": x, "alpha**3": x ** 3, "q": rng.standard_normal(len(T))})
    y = 0.3 * x + 1e-4 * rng.standard_normal(len(T))
    assert eliminate_terms(X, y, ("alpha", "alpha**3", "q"), ("alpha",)) == (("alpha",), ["q", "alpha**3"])
    assert eliminate_terms(X, y, ("alpha", "q"), ("alpha", "q")) == (("alpha", "q"), [])
    y3 = -200.0 * x ** 3 + 0.3 * x + 1e-4 * rng.standard_normal(len(T))
    assert eliminate_terms(X, y3, ("alpha", "alpha**3", "q"), ("alpha",)) == (("alpha", "alpha**3"), ["q"])
