"""The method-disagreement std (statistics.with_disagreement, oem/fem ``ls_disagreement``):
honest against a Monte-Carlo truth where a model-structure error moves the efficient estimate
from manoeuvre to manoeuvre, silent where the model is right."""

from __future__ import annotations

import numpy as np

from flightid.estimators import make_estimator
from flightid.noise import add_noise
from flightid.report.tables import std_kind
from flightid.statistics import with_disagreement

TRIALS = 4000


def _honesty(err, std) -> float:
    return float(np.sqrt(np.mean((err / std) ** 2)))


def test_right_model_leaves_the_std_alone():
    # both estimators unbiased: output error's noise is part of least squares' (it is the more
    # efficient of the two), least squares has its own on top
    rng = np.random.default_rng(1)
    s1, s2 = 0.05, 0.12
    e1 = rng.normal(0, s1, TRIALS)
    e2 = e1 + rng.normal(0, np.sqrt(s2 ** 2 - s1 ** 2), TRIALS)
    std = with_disagreement(np.full(TRIALS, s1), np.full(TRIALS, s2), e1 - e2)
    assert np.mean(std > s1) < 0.02            # the conservative variance: fewer alarms than 5 %
    assert 0.95 < _honesty(e1, std) < 1.05


def test_structure_error_is_covered_where_least_squares_sees_it():
    # output error pulled by a structure error b that differs per manoeuvre (sd 0.3, six times
    # its own std): its bound is 6 times too small; least squares (std 0.08) is not pulled
    rng = np.random.default_rng(2)
    s1, s2 = 0.05, 0.08
    b = rng.normal(0, 0.3, TRIALS)
    e1 = b + rng.normal(0, s1, TRIALS)
    e2 = rng.normal(0, s2, TRIALS)
    std = with_disagreement(np.full(TRIALS, s1), np.full(TRIALS, s2), e1 - e2)
    truth_spread = float(np.std(e1))
    assert _honesty(e1, np.full(TRIALS, s1)) > 5.5
    # where the disagreement is below least squares' noise the error stays hidden (|b| < 0.18
    # keeps the bound): the honesty comes near 1, not to it, and never below
    assert 0.8 < _honesty(e1, std) < 2.0
    assert 0.5 * truth_spread < float(np.median(std[std > s1])) < 2.0 * truth_spread


def test_oem_option_widens_only_where_it_disagrees(independent_record):
    rec = add_noise(independent_record, 2.0, seed=3)
    est = make_estimator("oem", axis="lateral", ls_disagreement=True).fit(rec)
    ls = make_estimator("ls", axis="lateral").fit(rec)
    widened = est.diagnostics["ls_disagreement"]
    for p in est.parameters:
        if p.endswith("_0") or p not in ls.parameters or not est.std(p):
            assert p not in widened
            continue
        before = widened[p]["std_before"] if p in widened else est.std(p)
        d2, v = (est.value(p) - ls.value(p)) ** 2, before ** 2 + ls.std(p) ** 2
        if p in widened:
            assert d2 > 3.84 * v and np.isclose(est.std(p) ** 2, d2 - ls.std(p) ** 2)
        else:
            assert d2 <= 3.84 * v * (1 + 1e-9)
    assert "least squares" in std_kind(est)[0]
