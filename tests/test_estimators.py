"""The result contract every estimator keeps (flightid.base), checked for ls, oem,
the Delta methods and fem on one short noiseless record of the 3-DOF simulator: one result type, the same
fields, fit statistics keyed by coefficient, options stored as given."""

from __future__ import annotations

import math
import time

import pytest

import flightid
from flightid import (Estimate, FilterError, FlightIDError, FlightPathReconstruction, LeastSquares, OutputError,
                      RefinedDelta)
from flightid.estimators import REGISTRY, make_estimator
from flightid.manoeuvres import preset
from flightid.records import LATERAL_COEFFICIENTS, LATERAL_PARAMETERS, FlightRecord
from flightid.simulation.lateral import simulate_lateral

#: method -> (class, options given); each is given a tuple, which must stay a tuple. fem stops
#: after 3 iterations: these tests check the result's form and the options' round trip (a capped
#: fit still fits the noiseless record to R2 > 0.9999); test_filter_error.py checks its numbers.
OPTIONS = {
    "ls": (LeastSquares, {"regressors": ("beta", "p", "r", "da", "dr")}),
    "oem": (OutputError, {"biases": ("ay", "pdot", "rdot"), "max_iterations": 30}),
    "delta-refined": (RefinedDelta, {"ensemble": 1, "extra_inputs": ()}),
    "fem": (FilterError, {"process_noise": ("v", "p"), "max_iterations": 3}),
}
ESTIMATORS = {m: (lambda cls=cls, kw=kw: cls(**kw)) for m, (cls, kw) in OPTIONS.items()}


@pytest.fixture(scope="module")
def stored_record(tmp_path_factory):
    """A 12 s noiseless case-5 record, written and read back (so that it has a path)."""
    csv, _ = simulate_lateral(preset("case5"), duration=12.0).write(tmp_path_factory.mktemp("rec") / "case5")
    return FlightRecord.read(csv)


@pytest.mark.parametrize("method", list(ESTIMATORS))
def test_every_method_returns_the_one_result_type(method, stored_record):
    estimator = ESTIMATORS[method]()
    before = time.perf_counter()
    est = estimator.fit(stored_record)
    wall = time.perf_counter() - before
    assert type(est) is Estimate and est.method == method == estimator.method
    assert set(est.parameters) == set(LATERAL_PARAMETERS)
    assert isinstance(est.timing_s, float) and 0 < est.timing_s <= wall
    assert isinstance(est.warnings, list) and all(isinstance(w, str) and "\n" not in w for w in est.warnings)
    assert "warnings" not in est.diagnostics and "timing_s" not in est.diagnostics and "fit" not in est.diagnostics
    # fit statistics keyed by coefficient, for every method; noiseless data: the model explains them
    assert set(est.fit) == set(LATERAL_COEFFICIENTS)
    for c in LATERAL_COEFFICIENTS:
        assert math.isfinite(est.fit[c]["R2"]) and est.fit[c]["R2"] > 0.9999, (c, est.fit[c])
        assert {"residual_std", "lag1_autocorrelation", "durbin_watson", "max_abs_residual"} <= set(est.fit[c])
    assert est.record == "case5" and est.record_path == str(stored_record.path)
    assert est.options == {k: list(v) if isinstance(v, tuple) else v for k, v in estimator.get_params().items()}


def test_several_records_give_lists_of_names_and_paths(stored_record):
    other = simulate_lateral(preset("case5"), duration=10.0).window(0, 10)
    est = LeastSquares().fit([stored_record, other])
    assert est.record == ["case5", "case5"] and est.record_path == [str(stored_record.path), None]


def test_oem_fit_is_the_coefficient_model_and_outputs_fit_is_separate(stored_record):
    """The oem ``fit``: the linear model with the oem estimates on the measured regressors,
    against the measured coefficients (checked by evaluating that model here)."""
    import numpy as np

    from flightid.coefficients import coefficient_table, regressor_table

    est = OutputError().fit(stored_record)
    X, Y = regressor_table(stored_record), coefficient_table(stored_record)
    for c in LATERAL_COEFFICIENTS:
        model = est.value(f"{c}_0") + sum(est.value(f"{c}_{x}") * X[x].to_numpy() for x in X.columns)
        res = Y[c].to_numpy() - model
        assert est.fit[c]["residual_std"] == pytest.approx(np.sqrt(np.mean(res ** 2)), rel=1e-9)
    assert set(est.diagnostics["outputs_fit"]) == {"beta", "p", "r", "phi", "ay", "pdot", "rdot"}


@pytest.mark.parametrize("method", list(ESTIMATORS))
def test_options_are_stored_as_given(method):
    cls, given = OPTIONS[method]
    estimator = cls(**given)
    params = estimator.get_params()
    for name, value in given.items():
        assert params[name] is value, name  # the very object given: a tuple stays a tuple
    defaults = {k: p.default for k, p in __import__("inspect").signature(cls).parameters.items()
                if p.kind == p.POSITIONAL_OR_KEYWORD}
    assert set(params) == set(defaults)  # one attribute per argument, old names not among them
    assert all(params[k] == v for k, v in defaults.items() if k not in given)
    again = cls(**params)
    assert again.get_params() == params and repr(again) == repr(estimator)
    assert repr(estimator).startswith(type(estimator).__name__ + "(")
    assert all(f"{k}={v!r}" in repr(estimator) for k, v in params.items())


def test_bad_options_are_stored_then_refused_by_fit_and_make_estimator(stored_record):
    bad = LeastSquares(regressors=("beta", "q"))
    assert bad.regressors == ("beta", "q")
    with pytest.raises(FlightIDError, match="unknown regressor 'q'"):
        bad.fit(stored_record)
    with pytest.raises(FlightIDError, match="unknown regressor 'q'"):
        make_estimator("ls", regressors=["beta", "q"])
    with pytest.raises(FlightIDError, match="unknown ls option 'mode'"):
        make_estimator("ls", mode="paper")


def test_estimator_classes_importable_from_the_package():
    from flightid import estimators

    assert {estimators.LeastSquares, estimators.OutputError, estimators.PaperDelta, estimators.RefinedDelta,
            estimators.OutputErrorDelta, estimators.FilterError, estimators.FrequencyEquationError,
            estimators.FrequencyOutputError} == {estimators.estimator_class(m) for m in REGISTRY}
    assert flightid.RefinedDelta is estimators.RefinedDelta and flightid.OutputErrorDelta is estimators.OutputErrorDelta
    assert flightid.FrequencyEquationError is estimators.FrequencyEquationError
    assert flightid.LeastSquares is LeastSquares and FlightPathReconstruction.__name__ == "FlightPathReconstruction"
    with pytest.raises(AttributeError):
        flightid.NoSuchEstimator  # noqa: B018


def test_one_fit_and_every_option_documented():
    """Every method's ``fit`` is the base class's (options checked, then the fit); every
    constructor option is a plain keyword with a default, described in the class docstring
    (``name : text``); the Delta methods have at most 12 options each."""
    import inspect
    import re

    from flightid.base import Estimator
    from flightid.estimators import estimator_class

    for method in REGISTRY:
        cls = estimator_class(method)
        assert cls.method == method and cls.fit is Estimator.fit, method
        params = list(inspect.signature(cls.__init__).parameters.values())[1:]
        assert all(p.kind is p.POSITIONAL_OR_KEYWORD and p.default is not p.empty for p in params), method
        doc = "\n".join(klass.__doc__ or "" for klass in cls.__mro__)
        for p in params:
            assert re.search(rf"^\s*(\w+, )*{p.name}(, \w+)* : ", doc, re.M), (method, p.name)
        if method.startswith("delta"):
            assert len(params) <= 12, (method, len(params))


@pytest.mark.usefixtures("no_pixels")
def test_cli_estimate_names_the_record_and_compare_finds_it_by_path(stored_record, tmp_path, monkeypatch):
    """`flightid estimate` writes record = the name and record_path = the path given; `compare`
    run from elsewhere finds the record through that path (relative to the estimate's folder)."""
    import os

    from flightid.cli import main
    from flightid.records import Estimate

    work = tmp_path / "work"
    (work / "rec").mkdir(parents=True)
    stored_record.write(work / "rec" / "case5")
    monkeypatch.chdir(work)
    assert main(["estimate", os.path.join("rec", "case5.csv"), "-o", "ls.json"]) == 0
    est = Estimate.read(work / "ls.json")
    assert est.record == "case5" and est.record_path == os.path.join("rec", "case5.csv")
    monkeypatch.chdir(tmp_path)
    assert main(["compare", str(work / "ls.json"), "-o", "rep"]) == 0
    assert "not found" not in (tmp_path / "rep" / "report.md").read_text()
