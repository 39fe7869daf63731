"""Stepwise regression (flightid.estimators.stepwise), the model file and its terms in ls/oem."""

import numpy as np
import pytest

from flightid.cli import main
from flightid.errors import FlightIDError
from flightid.estimators import make_estimator
from flightid.estimators.stepwise import StepwiseRegression, candidate_pool, f_threshold, search
from flightid.estimators.structure import structure
from flightid.manoeuvres import preset
from flightid.models.model_file import ModelSpec, from_dict, read_model
from flightid.models.terms import parse_term
from flightid.simulation import simulate


def _synthetic(n=3000, seed=0):
    rng = np.random.default_rng(seed)
    X = rng.standard_normal((n, 6))
    y = 1.0 + 2.0 * X[:, 0] - 1.0 * X[:, 2] + 0.5 * X[:, 0] * X[:, 1] + 0.05 * rng.standard_normal(n)
    A = np.column_stack([X, X[:, 0] * X[:, 1], X[:, 2] ** 2])
    return A, y, ["x0", "x1", "x2", "x3", "x4", "x5", "x0*x1", "x2**2"]


def test_search_finds_the_true_terms_of_a_synthetic_regression():
    A, y, names = _synthetic()
    steps = search(A, y, names, 4.0, 4.0)
    best = min(steps, key=lambda s: s.PSE)
    assert set(best.terms) == {"x0", "x2", "x0*x1"}
    assert [s.action for s in steps][:4] == ["start", "enter", "enter", "enter"]
    assert steps[1].term == "x0"  # the largest partial F first


def test_pse_keeps_out_a_term_of_partial_f_above_the_threshold():
    """A true but tiny term (F well above 4) adds less to the fit than sigma_max^2 p/N costs."""
    rng = np.random.default_rng(1)
    n = 400
    X = rng.standard_normal((n, 2))
    y = 3.0 * X[:, 0] + 0.02 * X[:, 1] + 0.05 * rng.standard_normal(n)
    steps = search(X, y, ["a", "b"], 4.0, 4.0)
    assert [s.term for s in steps] == ["", "a", "b"] and steps[2].F > 4.0
    assert min(steps, key=lambda s: s.PSE).terms == ("a",)


def test_pse_with_the_residual_variance_keeps_the_tiny_term():
    """With sigma_max^2 the noise variance (0.05^2) instead of y's (about 9), the term b
    (it lowers the mean squared residual by 0.02^2 = 4e-4 >> 0.0025/400) is kept."""
    rng = np.random.default_rng(1)
    n = 400
    X = rng.standard_normal((n, 2))
    y = 3.0 * X[:, 0] + 0.02 * X[:, 1] + 0.05 * rng.standard_normal(n)
    steps = search(X, y, ["a", "b"], 4.0, 4.0, sigma2=0.05 ** 2)
    assert min(steps, key=lambda s: s.PSE).terms == ("a", "b")


def test_f_threshold_scales_with_the_effective_sample_size():
    """White residuals: the F quantile itself; AR(1) of rho 0.8: N/N_eff = (1+rho)/(1-rho) = 9 times it."""
    from scipy import stats

    rng = np.random.default_rng(5)
    n = 20000
    white = rng.standard_normal(n)
    assert f_threshold(white, 6, 0.99) == pytest.approx(stats.f.ppf(0.99, 1, n - 6), rel=0.05)
    ar = np.zeros(n)
    for i in range(1, n):
        ar[i] = 0.8 * ar[i - 1] + white[i]
    n_eff = n * 0.2 / 1.8
    assert f_threshold(ar, 6, 0.99) == pytest.approx(stats.f.ppf(0.99, 1, n_eff - 6) * 9.0, rel=0.05)


def test_f_to_remove_takes_out_a_term_the_later_ones_explain():
    rng = np.random.default_rng(2)
    n = 2000
    b, c = rng.standard_normal(n), rng.standard_normal(n)
    a = b + c + 0.3 * rng.standard_normal(n)
    y = b + c + 0.1 * rng.standard_normal(n)
    steps = search(np.column_stack([a, b, c]), y, ["a", "b", "c"], 4.0, 4.0)
    assert ("leave", "a") in [(s.action, s.term) for s in steps]
    assert set(steps[-1].terms) == {"b", "c"}


def test_fifty_term_pool_on_3000_samples_is_fast():
    import time

    rng = np.random.default_rng(3)
    A = rng.standard_normal((3000, 50))
    y = A[:, :5] @ np.arange(1, 6) + 0.1 * rng.standard_normal(3000)
    t0 = time.perf_counter()
    search(A, y, [f"x{i}" for i in range(50)], 4.0, 4.0)
    assert time.perf_counter() - t0 < 2.0


def test_terms_are_canonical_and_bad_ones_named():
    assert parse_term("abs(beta)*beta", "lateral").name == "beta*abs(beta)"
    assert parse_term("r*alpha", "lateral").name == "r*alpha"
    assert parse_term("alpha*alpha", "longitudinal").name == "alpha2"
    with pytest.raises(FlightIDError, match="'sin\\(beta\\)'"):
        parse_term("sin(beta)", "lateral")
    assert len(candidate_pool("lateral")) == len(set(candidate_pool("lateral")))


def test_model_file_round_trip(tmp_path):
    spec = from_dict({"axis": "lateral", "terms": {"Cn": ["beta", "r", "beta*beta", "beta*abs(beta)"]}})
    path = tmp_path / "m.toml"
    path.write_text(spec.to_toml())
    back = read_model(path)
    assert back.terms == spec.terms and back.terms["Cn"] == ("beta", "r", "beta**2", "beta*abs(beta)")
    assert "Cn_beta*abs(beta)" in back.parameters() and "Cn_p" not in back.parameters()


@pytest.fixture(scope="module")
def cubic_record():
    """3-DOF case 5 with a known cubic yawing-moment term Cn += -40 beta^3, 1 % noise."""
    return simulate(preset("case5"), "lateral", noise_pct=1, seed=4, nonlinear={"Cn_beta3": -40.0})


def test_stepwise_finds_the_cubic_term_and_ls_refits_it(cubic_record):
    result = structure(cubic_record, "lateral")
    extra = {c: [t for t in s.terms if t not in ("beta", "p", "r", "da", "dr")] for c, s in result.coefficients.items()}
    assert extra == {"Cy": [], "Cl": [], "Cn": ["beta**3"]}
    est = make_estimator("ls", model=result.model).fit(cubic_record)
    truth = cubic_record.meta["truth"]
    assert abs(est.value("Cn_beta**3") + 40.0) < 3 * est.std("Cn_beta**3")
    assert abs(est.value("Cn_beta") - truth["Cn_beta"]) < 3 * est.std("Cn_beta")


@pytest.mark.parametrize("options", [{"pse_variance": "pool"}, {"criterion": "f_test"}])
def test_the_other_rules_find_the_cubic_term(cubic_record, options):
    result = structure(cubic_record, "lateral", **options)
    assert "beta**3" in result.coefficients["Cn"].terms and result.options[next(iter(options))] == next(iter(options.values()))
    if "criterion" in options:
        assert all(s.chosen_step == len(s.steps) - 1 for s in result.coefficients.values())
    with pytest.raises(FlightIDError, match="pse_variance"):
        StepwiseRegression(pse_variance="mean").fit(cubic_record)


def test_the_refit_std_of_a_term_of_tiny_values_is_not_cut_off():
    """A term of values ~1e-6 (a cube of a normalised rate) gets the std of its scaled column."""
    from flightid.estimators.stepwise import refit

    rng = np.random.default_rng(6)
    x = rng.standard_normal((500, 2)) * [1.0, 1e-6]
    y = x @ [2.0, -1e4] + 0.01 * rng.standard_normal(500)
    params = refit("C", x, y, ("a", "b"), None)[0]
    expected = 0.01 / np.sqrt(((x[:, 1] - x[:, 1].mean()) ** 2).sum())
    assert params["C_b"]["std"] == pytest.approx(expected, rel=0.1)
    assert abs(params["C_b"]["value"] + 1e4) < 4 * expected


@pytest.mark.parametrize("method", ["oem", "fem"])
def test_output_and_filter_error_fit_an_extra_term(cubic_record, method):
    model = {"axis": "lateral", "terms": {"Cn": ["beta", "p", "r", "da", "dr", "beta**3"]}}
    est = make_estimator(method, model=model, axis="lateral").fit(cubic_record)
    truth = cubic_record.meta["truth"]
    assert abs(est.value("Cn_beta**3") + 40.0) < 3 * est.std("Cn_beta**3")
    for name in ("Cn_beta", "Cn_r"):
        assert abs(est.value(name) - truth[name]) < 3 * est.std(name)


def test_cli_errors_are_one_line(tmp_path, capsys):
    sim = tmp_path / "c5"
    assert main(["simulate", "--model", "lateral", "--case", "5", "-o", str(sim)]) == 0
    bad = tmp_path / "bad.toml"
    bad.write_text('axis = "lateral"\n[terms]\nCn = ["beta", "tan(beta)"]\n')
    capsys.readouterr()
    assert main(["estimate", f"{sim}.csv", "--method", "ls", "--model", str(bad), "-o", str(tmp_path / "e.json")]) != 0
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "'tan(beta)'" in err
    assert main(["structure", f"{sim}.csv", "--term", "beta+", "-o", str(tmp_path / "s")]) != 0
    assert "'beta+'" in capsys.readouterr().err
    # checked before any record is read (the record named does not exist), for both methods
    for method in ("stepwise", "mof"):
        assert main(["structure", str(tmp_path / "none.csv"), "--method", method, "--pool", "given",
                     "-o", str(tmp_path / "g")]) != 0
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and 'pool "given" needs at least one expression in terms' in err, err
    assert main(["structure", f"{sim}.csv", "-o", str(tmp_path / "s")]) == 0
    assert read_model(tmp_path / "s" / "model.toml").axis == "lateral"
    assert main(["structure", f"{sim}.csv", "-o", str(tmp_path / "s")]) != 0  # exists: needs --force
    model = str(tmp_path / "s" / "model.toml")
    assert main(["estimate", f"{sim}.csv", "--method", "ls", "--model", model, "-o", str(tmp_path / "e.json")]) == 0
    assert main(["validate", str(tmp_path / "e.json"), f"{sim}.csv", "--model", str(bad), "-o", str(tmp_path / "w")]) != 0
    assert "'tan(beta)'" in capsys.readouterr().err


def test_an_extra_term_in_the_compiled_models_is_its_product_with_a_derivative():
    """Lateral: the term r*beta with weight k is Cn_r larger by k*beta at that state;
    longitudinal: alpha*de with weight k is CL_de larger by k*alpha."""
    from flightid.models import lateral as lat
    from flightid.models import longitudinal as lon
    from flightid.models.terms import term_table

    c = np.array([20000.0, 1e5, 3e5, 4e5, 1e4, 65.0, 14.0] + [0.0] * 9)
    D = np.zeros((3, 7))
    D[:, :6] = [[0, -1.1, 0.3, 0.7, 0.03, 0.19], [0, -0.12, -0.97, 0.42, -0.25, 0.05], [0, 0.28, -0.11, -0.5, 0, -0.17]]
    D[2, 6] = 4.0
    args = (3.0, 0.1, 0.05, 0.02, 0.01, 0.03, 100.0, 6.0, 0.01, 0.99, 0.05, 0.8, 0.0, -9.8)
    v, u = args[0], args[6]
    beta = np.arcsin(v / np.sqrt(u * u + v * v + args[7] ** 2))
    with_term = lat.model_rates(*args, D, c, True, term_table([parse_term("r*beta", "lateral")], "lateral"))
    shifted = D[:, :6].copy()
    shifted[2, 3] += 4.0 * beta
    assert np.allclose(with_term, lat.model_rates(*args, shifted, c, True, lat.NO_TERMS), rtol=1e-12, atol=1e-14)
    cl = np.array([20000.0, 1e5, 3e5, 4e5, 1e4, 65.0, 3.2] + [0.0] * 11 + [1.0, 0.0, 9.81])
    DL = np.zeros((3, 7))
    DL[:, :6] = [[0.25, 5.1, 0, 8.0, 0.4, 0], [0.03, 0.1, 0.5, 0, 0.01, 0], [0.0, -1.3, 0, -25.0, -1.5, -6.0]]
    DL[0, 6] = 2.0
    largs = (100.0, 6.0, 0.01, 0.05, -0.02, 5000.0, 0.0, 0.0, 0.0, 0.0, 0.8)
    alpha = np.arctan2(6.0, 100.0)
    with_term = lon.model_rates(*largs, DL, cl, lon.NO_HIDDEN, term_table([parse_term("de*alpha", "longitudinal")],
                                                                        "longitudinal"))
    shifted = DL[:, :6].copy()
    shifted[0, 4] += 2.0 * alpha
    assert np.allclose(with_term, lon.model_rates(*largs, shifted, cl, lon.NO_HIDDEN, lon.NO_TERMS), rtol=1e-12, atol=1e-12)


def test_validate_flies_the_terms_the_estimate_names(cubic_record):
    from flightid.validation import validate

    other = simulate(preset("case5"), "lateral", noise_pct=1, seed=9, nonlinear={"Cn_beta3": -40.0})
    model = {"axis": "lateral", "terms": {"Cn": ["beta", "p", "r", "da", "dr", "beta**3"]}}
    cubic = make_estimator("ls", model=model).fit(cubic_record)
    linear = make_estimator("ls").fit(cubic_record)
    u = validate({"cubic": cubic, "linear": linear}, [other]).table
    r = u[u["output"] == "rdot"].set_index("method")["theil_u"]
    assert r["cubic"] < 0.8 * r["linear"]


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_jsbsim_cubic_term_is_found_and_no_other(seed):
    """The study's JSBSim generator (Cn += -60 beta^3, case 5, 1 % noise) on a few seeds."""
    rec = simulate(preset("case5"), "jsbsim", noise_pct=1, seed=seed, nonlinear={"Cn_beta3": -60.0})
    assert rec.meta["truth_nonlinear"] == {"Cn_beta3": -60.0}
    result = structure(rec, "lateral")
    extra = {c: [t for t in s.terms if t not in ("beta", "p", "r", "da", "dr")] for c, s in result.coefficients.items()}
    assert extra == {"Cy": [], "Cl": [], "Cn": ["beta**3"]}
    p = result.coefficients["Cn"].parameters["Cn_beta**3"]
    assert abs(p["value"] + 60.0) < 3 * p["std"]


def test_a_run_file_names_the_model_file_relative_to_itself(tmp_path):
    from flightid.runs.config import Config

    (tmp_path / "m.toml").write_text('axis = "lateral"\n[terms]\nCn = ["beta", "p", "r", "da", "dr", "beta**3"]\n')
    data = {"output": str(tmp_path / "o"), "records": [{"model": "lateral", "case": 5}],
            "methods": [{"method": "ls", "model": "m.toml"}, {"method": "oem", "model": "m.toml"}]}
    config = Config.from_dict(data, base_dir=tmp_path)
    assert all(m.options["model"] == str(tmp_path / "m.toml") for m in config.methods)
    bad = dict(data, methods=[{"method": "ls", "model": "missing.toml"}])
    with pytest.raises(FlightIDError, match="model file .*missing.toml not found"):
        Config.from_dict(bad, base_dir=tmp_path)


def test_ls_estimates_a_term_of_tiny_values_within_3_std():
    """A model-file term on its own scale (p**3 of the normalised roll rate, values ~1e-6) is
    excited where p is: least squares estimates it (the 3-DOF truth Cl += -1e4 p^3), not marks it."""
    rec = simulate(preset("case5"), "lateral", noise_pct=1.0, seed=1, nonlinear={"Cl_p3": -1.0e4})
    spec = ModelSpec("lateral", {"Cl": ["beta", "p", "r", "da", "dr", "p**3"]})
    entry = make_estimator("ls", model=spec).fit(rec).parameters["Cl_p**3"]
    assert entry["std"] is not None and 0 < entry["std"] < 2e3
    assert abs(entry["value"] + 1.0e4) < 3 * entry["std"]


def test_the_derivative_along_alpha_is_the_refit_models_slope_and_follows_the_truth():
    """derivative_along against a finite difference of the refit model (alpha moved by +-h on
    the record) with square, cubic and product terms held in (alpha*abs(alpha) is screened out
    as alpha**2: alpha stays positive; the abs terms' slopes are the next test's); and on the
    independent generator's
    Cm += -10 alpha^2 (1 % noise) the chosen model's dCm/dalpha, averaged over the lower and
    the upper quarter of alpha, within 3 of its stds of the truth Cm_alpha - 20 alpha."""
    from flightid.estimators.stepwise import derivative_along
    from flightid.models.terms import term_columns
    from flightid.noise import add_noise
    from flightid.simulation.independent.longitudinal import independent_longitudinal_record

    rec = add_noise(independent_longitudinal_record(nonlinear={"Cm_alpha2": -10.0}), 1.0, 1)
    keep = ["alpha", "q", "de", "alpha**2", "alpha**3", "alpha*de", "alpha*abs(alpha)"]
    held = structure(rec, "longitudinal", keep=keep)
    cs = held.coefficients["Cm"]
    theta = np.array([p["value"] for p in cs.parameters.values()])
    h = 1e-6

    def model(r):
        return term_columns(r, "longitudinal", list(cs.terms)).to_numpy() @ theta[1:]

    fd = (model(rec.with_channels(alpha=rec["alpha"] + h)) - model(rec.with_channels(alpha=rec["alpha"] - h))) / (2 * h)
    slope, G, C = derivative_along(held, rec, "Cm", "alpha")
    assert np.allclose(slope, fd, rtol=1e-5, atol=1e-6 * np.abs(fd).max())
    assert G.shape == (len(rec), len(cs.parameters)) and C.shape == (len(cs.parameters),) * 2
    chosen = structure(rec, "longitudinal")
    slope, G, C = derivative_along(chosen, rec, "Cm", "alpha")
    alpha = rec["alpha"]
    truth = rec.meta["truth"]["Cm_alpha"] - 20.0 * alpha
    for rows in (alpha <= np.quantile(alpha, 0.25), alpha >= np.quantile(alpha, 0.75)):
        g = G[rows].mean(axis=0)
        assert abs(slope[rows].mean() - truth[rows].mean()) < 3.0 * np.sqrt(g @ C @ g)


def test_a_terms_slope_is_its_finite_difference_across_zero():
    """Term.slope against a central difference of Term.values on beta and p crossing zero
    (abs powers, products, powers, a term without beta), and 0 at abs's kink."""
    rng = np.random.default_rng(3)
    table = {"beta": rng.uniform(-0.2, 0.2, 200), "p": rng.uniform(-0.5, 0.5, 200)}
    h = 1e-7
    for name in ("beta*abs(beta)", "abs(beta)", "beta**3", "beta*p", "beta**2*abs(p)", "abs(beta)*p**2", "p"):
        term = parse_term(name, "lateral")
        up, down = (term.values({**table, "beta": table["beta"] + s}) for s in (h, -h))
        assert np.allclose(term.slope(table, "beta"), (up - down) / (2 * h), rtol=1e-6, atol=1e-9), name
    zero = {"beta": np.zeros(3), "p": np.ones(3)}
    assert np.array_equal(parse_term("abs(beta)", "lateral").slope(zero, "beta"), np.zeros(3))
