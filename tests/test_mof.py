"""Multivariate orthogonal functions (flightid.estimators.orthogonal) and the selection methods of
``flightid structure`` (flightid.estimators.structure)."""

import time

import numpy as np
import pytest

from flightid.cli import main, parse_args
from flightid.errors import FlightIDError
from flightid.estimators.orthogonal import OrthogonalFunctions, _standardised, decompose, orthogonalise, rank_functions
from flightid.estimators.stepwise import StepwiseRegression
from flightid.estimators.structure import SELECTION_METHODS, structure
from flightid.manoeuvres import preset
from flightid.models.model_file import read_model
from flightid.runs.options import descriptions, options_of
from flightid.simulation import simulate

LINEAR = ("beta", "p", "r", "da", "dr")


def _polynomial_candidates(n=2000, seed=0):
    """Correlated variables and their polynomial terms (as a flight's regressors are)."""
    rng = np.random.default_rng(seed)
    x = rng.standard_normal((n, 3))
    x[:, 1] += 0.8 * x[:, 0]
    cols = [x[:, 0], x[:, 1], x[:, 2], x[:, 0] ** 2, x[:, 0] * x[:, 1], x[:, 0] ** 3, x[:, 1] * np.abs(x[:, 1])]
    return np.column_stack(cols), ["x0", "x1", "x2", "x0**2", "x0*x1", "x0**3", "x1*abs(x1)"]


@pytest.mark.parametrize("order", ["greedy", "correlation"])
def test_the_orthogonal_functions_are_orthogonal_and_span_the_candidates(order):
    A, _ = _polynomial_candidates()
    y = A @ np.arange(1.0, 8.0)
    Z, _ = _standardised(A)
    gen = orthogonalise(Z, y - y.mean(), [2], order)
    k = len(gen.order)
    assert k == 7 and gen.order[0] == 2 and not gen.dependent
    assert np.abs(gen.Q.T @ gen.Q - np.eye(k)).max() < 1e-10 and gen.orthogonality < 1e-10
    assert np.abs(gen.Q.sum(axis=0)).max() < 1e-10  # orthogonal to the constant function too
    assert np.abs(Z[:, gen.order] - gen.Q @ gen.R).max() < 1e-12 and np.allclose(np.tril(gen.R, -1), 0.0)


def test_a_candidate_that_is_a_combination_of_others_gives_no_function():
    A, _ = _polynomial_candidates()
    A = np.column_stack([A, A[:, 0] - 2.0 * A[:, 3]])
    Z, _ = _standardised(A)
    gen = orthogonalise(Z, Z[:, 0], [], "greedy")
    assert len(gen.order) == 7 and len(gen.dependent) == 1


def test_an_exact_polynomial_is_recovered_exactly_without_noise():
    """y = 1 + 2 x0 - x2 + 0.5 x0 x1 - 0.3 x0^3, the greedy order: exactly these four functions
    are retained (the others reduce nothing) and their decomposition gives the coefficients to
    rounding, zero for the other candidates."""
    A, names = _polynomial_candidates()
    y = 1.0 + 2.0 * A[:, 0] - A[:, 2] + 0.5 * A[:, 4] - 0.3 * A[:, 5]
    Z, scale = _standardised(A)
    zc = y - y.mean()
    gen = orthogonalise(Z, zc, [], "greedy")
    ranking, chosen = rank_functions(gen, zc, [names[j] for j in gen.order], 0)
    assert chosen == 4 and {r.term for r in ranking[1:5]} == {"x0", "x2", "x0*x1", "x0**3"}
    assert ranking[4].R2 == pytest.approx(1.0, abs=1e-12) and max(r.reduction for r in ranking[5:]) < 1e-25
    theta = decompose(gen, [r.position - 1 for r in ranking[1:5]], zc, 0)
    got = {names[gen.order[i]]: theta[i] / scale[gen.order[i]] for i in range(len(theta))}
    want = {"x0": 2.0, "x2": -1.0, "x0*x1": 0.5, "x0**3": -0.3}
    assert max(abs(got[t] - want.get(t, 0.0)) for t in got) < 1e-10


def test_a_noiseless_record_gives_the_cubic_term_exactly():
    rec = simulate(preset("case5"), "lateral", noise_pct=0, seed=4, nonlinear={"Cn_beta3": -40.0})
    result = OrthogonalFunctions().fit(rec)
    assert result.method == "mof" and result.coefficients["Cn"].terms == LINEAR + ("beta**3",)
    assert all(s.terms == LINEAR for c, s in result.coefficients.items() if c != "Cn")
    params, truth = result.coefficients["Cn"].parameters, rec.meta["truth"]
    assert params["Cn_beta**3"]["value"] == pytest.approx(-40.0, abs=1e-8)
    assert all(params[f"Cn_{x}"]["value"] == pytest.approx(truth[f"Cn_{x}"], abs=1e-10) for x in LINEAR)


@pytest.fixture(scope="module")
def cubic_record():
    """3-DOF case 5 with a known cubic yawing-moment term Cn += -40 beta^3, 1 % noise."""
    return simulate(preset("case5"), "lateral", noise_pct=1, seed=4, nonlinear={"Cn_beta3": -40.0})


def test_mof_finds_the_known_term_on_a_seeded_short_record(cubic_record):
    result = structure(cubic_record, "lateral", method="mof")
    extra = {c: [t for t in s.terms if t not in LINEAR] for c, s in result.coefficients.items()}
    assert extra == {"Cy": [], "Cl": [], "Cn": ["beta**3"]}
    cn = result.coefficients["Cn"]
    assert abs(cn.parameters["Cn_beta**3"]["value"] + 40.0) < 3 * cn.parameters["Cn_beta**3"]["std"]
    assert cn.steps[cn.chosen_step].term == "beta**3" and cn.steps[0].rank == 0
    assert cn.details["orthogonality"] < 1e-10 and result.options["order"] == "greedy"
    with pytest.raises(FlightIDError, match="order"):
        OrthogonalFunctions(order="random").fit(cubic_record)


def test_fifty_candidates_on_3000_samples_within_two_seconds():
    rng = np.random.default_rng(3)
    A = rng.standard_normal((3000, 50))
    y = A[:, 3] - 0.5 * A[:, 10] * 1.0 + 0.1 * rng.standard_normal(3000)
    Z, _ = _standardised(A)
    zc = y - y.mean()
    started = time.perf_counter()
    gen = orthogonalise(Z, zc, [0, 1, 2], "greedy")
    ranking, chosen = rank_functions(gen, zc, [str(j) for j in gen.order], 3)
    decompose(gen, [r.position - 1 for r in ranking[1:chosen + 1]], zc, 3)
    assert time.perf_counter() - started < 2.0
    assert {r.term for r in ranking[1:3]} == {"3", "10"}


@pytest.mark.parametrize("name", list(SELECTION_METHODS))
def test_every_selection_option_is_documented_and_a_flag(name):
    cls = SELECTION_METHODS[name]
    options = {o.name for o in options_of(cls)}
    assert all(o.description for o in options_of(cls)) and set(descriptions(cls)) <= options
    args = parse_args(["structure", "r.csv", "-o", "out"])
    assert set(args.option_names) == {o.name for c in SELECTION_METHODS.values() for o in options_of(c)}
    assert options <= set(args.option_names) and args.method == "stepwise"


def test_cli_method_mof_and_its_errors(tmp_path, capsys):
    sim = tmp_path / "c5"
    assert main(["simulate", "--model", "lateral", "--case", "5", "--nonlinear", "Cn_beta3=-40", "--noise-pct", "1",
                 "-o", str(sim)]) == 0
    out = tmp_path / "s"
    assert main(["structure", f"{sim}.csv", "--method", "mof", "--order", "correlation", "-o", str(out)]) == 0
    assert "Multivariate orthogonal functions" in (out / "structure.md").read_text()
    assert read_model(out / "model.toml").axis == "lateral"
    capsys.readouterr()
    assert main(["structure", f"{sim}.csv", "--method", "mof", "--f-in", "3", "-o", str(tmp_path / "t")]) != 0
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "--f-in does not apply to --method mof" in err
    assert main(["structure", f"{sim}.csv", "--method", "swr", "-o", str(tmp_path / "t")]) != 0
    assert "stepwise, mof" in capsys.readouterr().err
    assert main(["structure", f"{sim}.csv", "--keep", "none", "--f-in", "5", "-o", str(tmp_path / "u")]) == 0
    assert "F to enter 5" in (tmp_path / "u" / "structure.md").read_text()
    assert isinstance(StepwiseRegression(keep="none"), StepwiseRegression)


@pytest.mark.parametrize("penalty", ["terms", "functions"])
def test_the_pse_counts_the_ordinary_terms_or_the_functions(penalty):
    """PSE = SSE/N + var(y) p/N, p = 1 + the last generation position retained (every candidate
    a retained function is made of) or 1 + the number of retained functions."""
    A, names = _polynomial_candidates(n=500, seed=2)
    rng = np.random.default_rng(2)
    y = A[:, 0] + 0.3 * A[:, 5] + 0.2 * A[:, 6] + 0.5 * rng.standard_normal(500)
    Z, _ = _standardised(A)
    zc = y - y.mean()
    gen = orthogonalise(Z, zc, [1], "correlation")
    ranking, chosen = rank_functions(gen, zc, [names[j] for j in gen.order], 1, penalty)
    n, sst = 500, float(zc @ zc)
    for r, row in enumerate(ranking):
        sse = sst - float((gen.Q[:, [0] + [x.position - 1 for x in ranking[1:r + 1]]].T @ zc) ** 2 @ np.ones(r + 1))
        p = 1 + (max([1] + [x.position for x in ranking[1:r + 1]]) if penalty == "terms" else 1 + r)
        assert row.PSE == pytest.approx(sse / n + sst / n * p / n, rel=1e-12)
    assert chosen == int(np.argmin([x.PSE for x in ranking]))
    with pytest.raises(FlightIDError, match="penalty"):
        OrthogonalFunctions(penalty="aic").fit(simulate(preset("case5"), "lateral", seed=1))
