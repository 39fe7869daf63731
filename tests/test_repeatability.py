"""Flight-to-flight repeatability (flightid.repeatability, [repeatability] of a run, the report's
section, ``flightid repeatability``): two elevator flights of another aircraft, written by a
simulator that shares no code with flightid (:mod:`flightid.simulation.independent.longitudinal`), with different
inputs and noise, judged against the stds ls and oem report."""

from __future__ import annotations

import copy
import json
import math

import numpy as np
import pandas as pd
import pytest

from flightid.simulation.independent import longitudinal as lon_sim
import flightid
from flightid import FlightIDError, LeastSquares, OutputError
from flightid.cli import main
from flightid.records import Estimate, to_json
from flightid.report.markdown import Document, to_markdown
from flightid.report.repeatability import difference_split, repeatability, repeatability_section, scatter, summary
from flightid.runs import Config, run
from flightid.runs.run import repeatability_axes
from flightid.noise import add_noise

SENSORS = dict(flow_position=(6.0, 0.0, 0.3), accel_position=(0.5, 0.0, 0.2), moment_reference=(0.15, 0.0, 0.0))


@pytest.fixture(scope="module")
def two_flights(independent_longitudinal):
    """Flight A: the default 3-2-1-1; flight B: a shorter, larger one later; 2 % noise, own seeds."""
    a = add_noise(independent_longitudinal, 2.0, seed=1)
    b = add_noise(lon_sim.independent_longitudinal_record(
        inputs=lon_sim.elevator_3211(unit=0.5, amplitude=-0.03, start=1.5), **SENSORS), 2.0, seed=2)
    a.name, b.name = "A", "B"
    return {m: {"A": est(a), "B": est(b)} for m, est in
            (("ls", lambda r: LeastSquares().fit(r)), ("oem", lambda r: OutputError().fit(r)))}


@pytest.mark.usefixtures("no_pixels")
@pytest.mark.parametrize("method", ["ls", "oem"])
def test_two_flights_agree_within_their_stds(two_flights, method):
    """Measured at these seeds: RMS(z) ls 1.17, oem 1.52 over the 9 derivatives (the offsets kept
    out); over four seed pairs 0.6-1.5, the spread of sqrt(chi-square(9) / 9)."""
    ests = two_flights[method]
    table = flightid.repeatability(ests)
    used = table[table["used"]]
    assert set(used["parameter"]) == {p for p in ests["A"].parameters if not p.endswith("_0")}
    assert set(table.loc[~table["used"], "parameter"]) == {"CL_0", "CD_0", "Cm_0"}
    for r in used.itertuples():  # against the estimates themselves
        a, b = ests["A"], ests["B"]
        assert r.difference == pytest.approx(a.value(r.parameter) - b.value(r.parameter))
        assert r.combined_std == pytest.approx(math.hypot(a.std(r.parameter), b.std(r.parameter)))
    assert np.isfinite(used["z"]).all()
    s = summary(table).iloc[0]
    assert 0.3 < s["rms_z"] < 2.0, s.to_dict()
    assert s["chi2"] == pytest.approx(float(np.sum(used["z"] ** 2)))  # two flights: Cochran's Q is z²
    assert s["dof"] == 9 and s["p_value"] > 0.005 and "consistent" in s["verdict"]


def understated(est: Estimate, factor: float) -> Estimate:
    out = copy.deepcopy(est)
    for e in out.parameters.values():
        if e.get("std") is not None:
            e["std"] = e["std"] / factor
    return out


@pytest.mark.usefixtures("no_pixels")
@pytest.mark.parametrize("method", ["ls", "oem"])
def test_understated_stds_are_caught(two_flights, method):
    ests = {k: understated(e, 10.0) for k, e in two_flights[method].items()}
    s = summary(repeatability(ests)).iloc[0]
    assert s["rms_z"] > 3.0 and s["within_2"] < 0.5 and s["p_value"] < 1e-6
    assert "too small" in s["verdict"]


def _estimate(record: str, values: dict, **flags) -> Estimate:
    params = {p: {"value": v, "std": s} for p, (v, s) in values.items()}
    for p, f in flags.items():
        params[p].update(f)
    return Estimate(method="ls", parameters=params, record=record)


@pytest.mark.usefixtures("no_pixels")
def test_three_flights_scatter_and_chi_square():
    """Equal stds: Cochran's Q is (K - 1) * sample variance / std², and the scatter ratio
    the sample std over the std; a parameter one flight does not determine is listed only."""
    vals = {"a": (-0.90, -0.18), "b": (-0.96, -0.22), "c": (-0.93, -0.30)}
    ests = {k: _estimate(k, {"Cl_p": (p, 0.02), "Cl_r": (r, 0.05), "Cl_0": (0.001, 1e-4)},
                         **({"Cl_r": {"identifiable": False}} if k == "c" else {}))
            for k, (p, r) in vals.items()}
    ests["c"].diagnostics = {"combinations": {"Cl_r + 0.4*Cl_p": {"value": -0.6}}}
    table = repeatability(ests)
    assert len(table) == 3 * 3  # three pairs, three parameters
    cl_r_c = table[(table["parameter"] == "Cl_r") & (table["flight_b"] == "c")]
    assert not cl_r_c["used"].any()
    assert "not identifiable in c (identifiable: Cl_r + 0.4*Cl_p)" in cl_r_c["reason"].iloc[0]
    s = summary(table).iloc[0]
    p = np.array([v[0] for v in vals.values()])
    q_cl_p = 2 * np.var(p, ddof=1) / 0.02 ** 2
    q_cl_r = (-0.18 + 0.22) ** 2 / (2 * 0.05 ** 2)  # a and b only
    assert s["chi2"] == pytest.approx(q_cl_p + q_cl_r) and s["dof"] == 2 + 1
    spread = scatter(table)
    assert list(spread["parameter"]) == ["Cl_p"]  # Cl_r: two flights only
    assert spread["ratio"].iloc[0] == pytest.approx(np.std(p, ddof=1) / 0.02)


LATERAL = {"Cl_beta": -0.1, "Cl_p": -0.9, "Cl_r": 0.2, "Cl_da": -0.25, "Cn_beta": 0.1, "Cn_r": -0.3, "Cl_0": 0.001}


def _two_flights(factor: float, kicks: dict) -> dict:
    """Two hand-written ls estimates: B's derivatives ``factor`` times A's, then ``kicks``
    {parameter: difference in combined stds} on A; every std 1 % of |value| (at least 5e-4)."""
    std = {p: 0.01 * max(abs(v), 0.05) for p, v in LATERAL.items()}
    a = {p: (v + kicks.get(p, 0.0) * math.sqrt(2) * std[p], std[p]) for p, v in LATERAL.items()}
    b = {p: (v * factor, std[p]) for p, v in LATERAL.items()}
    return {"A": _estimate("A", a), "B": _estimate("B", b)}


def test_repeatability_splits_the_differences_without_calling_them_bias():
    """B 10 % larger in magnitude than A on every derivative: the common relative difference is
    (1 - 1.1) / 1.05 exactly and takes all of sum z² (the spread about it is 0); with no factor
    and Cl_p 3 combined stds off alone, no common difference and the rest is the spread. The
    plain mean of z would miss the factor: the signs of the derivatives differ."""
    table = repeatability(_two_flights(1.10, {}))
    split = difference_split(table).iloc[0]
    assert split["derivatives"] == 6 and split["common"] == pytest.approx(-0.1 / 1.05, rel=1e-9)
    assert split["common_chi2"] == pytest.approx(6 * split["rms_z"] ** 2, rel=1e-9) and split["common_share"] == pytest.approx(1.0)
    assert split["spread_rms_z"] == pytest.approx(0.0, abs=1e-6)
    assert split["covered"] == pytest.approx(1 / split["rms_z"] ** 2)
    z = table.loc[table["used"], "z"]
    assert abs(z.mean()) < 0.5 * split["rms_z"]  # the plain mean of z: signs differ
    assert "A's derivatives 9.5 % (± 0.5 %) smaller in magnitude than B's" in split["sentence"]
    assert "describe the rest" in split["sentence"]

    table = repeatability(_two_flights(1.0, {"Cl_p": 3.0}))
    split = difference_split(table).iloc[0]
    assert split["rms_z"] == pytest.approx(3 / math.sqrt(6))
    assert "No common relative difference beyond its std" in split["sentence"]
    assert split["spread_rms_z"] ** 2 * 5 + split["common_chi2"] == pytest.approx(9.0)
    doc = Document("repeatability")
    doc.sections.append(repeatability_section(table))
    md = to_markdown(doc)
    assert "What the differences are" in md and "| ls | A - B | 6 | 1.22 | 67 % |" in md
    assert "cancels in a - b" in md and split["sentence"] in md
    assert "bias" not in split["sentence"].lower()


def _flight_estimate(records: dict, cl_p: float, std: float = 0.02) -> Estimate:
    """An ls estimate of ``records`` {name: (flight, manoeuvre kind)} giving Cl_p."""
    names = list(records)
    est = _estimate(names if len(names) > 1 else names[0], {"Cl_p": (cl_p, std)})
    est.diagnostics = {"flights": {n: f for n, (f, _) in records.items()},
                       "manoeuvres": {n: k for n, (_, k) in records.items()}}
    return est


@pytest.mark.usefixtures("no_pixels")
def test_flights_are_paired_with_flights_and_manoeuvres_by_kind():
    """Flights A and B, an aileron and a rudder manoeuvre each, estimated whole and by
    manoeuvre; flight C, an aileron manoeuvre only: A with B as flights, each manoeuvre with
    the same kind of the other flights, never an aileron with a rudder manoeuvre, never two of
    one flight; C is no flight of A's or B's kind, and every pair left out says why."""
    ests = [_flight_estimate({"a1": ("A", "da"), "a2": ("A", "dr")}, -0.90),
            _flight_estimate({"a1": ("A", "da")}, -0.91), _flight_estimate({"a2": ("A", "dr")}, -0.80),
            _flight_estimate({"b1": ("B", "da"), "b2": ("B", "dr")}, -0.92),
            _flight_estimate({"b1": ("B", "da")}, -0.93), _flight_estimate({"b2": ("B", "dr")}, -0.82),
            _flight_estimate({"c1": ("C", "da")}, -0.94)]
    table = repeatability(ests)
    pairs = set(zip(table["method"], table["flight_a"], table["flight_b"]))
    assert pairs == {("ls", "A", "B"), ("ls [manoeuvre da]", "A/a1", "B/b1"), ("ls [manoeuvre dr]", "A/a2", "B/b2"),
                     ("ls [manoeuvre da]", "A/a1", "C"), ("ls [manoeuvre da]", "B/b1", "C")}
    ab = table[table["flight_a"] == "A"].iloc[0]
    assert ab["z"] == pytest.approx(0.02 / math.hypot(0.02, 0.02))
    notes = table.attrs["not_paired"]["ls"]
    assert "A/a1 - B/b2: different manoeuvres (da; dr), not compared" in notes
    assert "A - C: not compared as flights, they hold different manoeuvres (da, dr; da)" in notes
    assert "A: its manoeuvres are not compared with each other (one flight)" in notes
    assert table.attrs["pairs"]["ls"][0] == "A - B (flights)"
    assert set(summary(table)["method"]) == {"ls", "ls [manoeuvre da]", "ls [manoeuvre dr]"}


@pytest.mark.parametrize("estimates, message", [
    ({"a": _estimate("a", {"Cl_p": (-0.9, 0.02)})}, "at least two flights, got 1"),
    ([_flight_estimate({"a": ("f1", "da"), "b": ("f2", "dr")}, -0.9), _estimate("c", {"Cl_p": (-0.9, 0.02)})],
     "an estimate of records of several flights"),
    ([_estimate("a", {"Cl_p": (-0.9, 0.02)}), _estimate("a", {"Cl_p": (-0.9, 0.02)})], "given twice"),
    ({"a": _estimate("a", {"Cl_p": (-0.9, 0.02)}), "b": _estimate("b", {"Cm_q": (-19.0, 1.0)})},
     "no pair of flights to judge with a parameter in common"),
])
@pytest.mark.usefixtures("no_pixels")
def test_repeatability_input_errors(estimates, message):
    with pytest.raises(FlightIDError, match=message) as exc:
        repeatability(estimates)
    assert "\n" not in str(exc.value)


@pytest.mark.usefixtures("no_pixels")
def test_different_methods_are_refused():
    a = _estimate("a", {"Cl_p": (-0.9, 0.02)})
    b = _estimate("b", {"Cl_p": (-0.9, 0.02)})
    b.method = "oem"
    with pytest.raises(FlightIDError, match="one method on different flights, got ls, oem"):
        repeatability([a, b])


# ---- a run with [repeatability] ----------------------------------------------------------------
def _run_data(tmp_path, **repeat):
    return {"output": str(tmp_path / "out"), "truth": True,
            "records": [{"model": "lateral", "case": 5, "noise_pct": 2.0, "seed": 1, "name": "f1"},
                        {"model": "lateral", "case": 5, "noise_pct": 2.0, "seed": 2, "name": "f2"}],
            "methods": [{"method": "ls"}, {"method": "oem"}], "repeatability": repeat}


@pytest.mark.usefixtures("no_pixels")
@pytest.mark.slow
def test_run_estimates_each_flight_and_reports(tmp_path):
    cfg = Config.from_dict(_run_data(tmp_path, records="all"), base_dir=tmp_path)
    res = run(cfg, progress=False)
    out = tmp_path / "out"
    for name in ("ls@f1", "ls@f2", "oem@f1", "oem@f2"):
        est = Estimate.from_dict(json.loads((out / "estimates" / f"{name}.json").read_text()))
        assert est.record == name.split("@")[1] and str(est.record_path).endswith(f"{est.record}.csv")
    assert all(e.record == ["f1", "f2"] for e in res.estimates)  # the joint reduction as before
    assert set(res.per_flight["oem"]) == {"f1", "f2"}
    s = pd.read_csv(out / "repeatability_summary.csv").set_index("method")
    assert s.loc["ls", "parameters"] == 15 and s.loc["oem", "parameters"] == 15
    assert (s["rms_z"] < 2.0).all() and np.isfinite(pd.read_csv(out / "repeatability.csv")["z"].dropna()).all()
    md = (out / "report.md").read_text()
    assert "## Flight-to-flight repeatability" in md and "oem: the stds" in md
    assert "Flight-to-flight repeatability" in (out / "report.html").read_text()
    other = tmp_path / "other"  # a per-flight estimate alone is refused without --force, before any work
    (other / "estimates").mkdir(parents=True)
    (other / "estimates" / "oem@f2.json").write_text("{}")
    with pytest.raises(FlightIDError, match=r"oem@f2.json exists; use --force"):
        run(cfg, output=other, progress=False)


@pytest.mark.parametrize("repeat, message", [
    ({"records": ["f1", "f9"]}, "no record named 'f9'"),
    ({"records": ["f1"]}, "needs records of at least two flights to compare, got 1"),
    ({"records": ["f1", "f1"]}, "needs records of at least two flights to compare, got 1"),
    ({"records": "f1"}, "must be \"all\" or a list of record names"),
    ({"records": ["f1", "f2"], "axis": "lateral"}, "unknown key 'axis'"),
])
@pytest.mark.usefixtures("no_pixels")
def test_repeatability_config_errors(tmp_path, repeat, message):
    with pytest.raises(FlightIDError, match=message) as exc:
        Config.from_dict(_run_data(tmp_path, **repeat), base_dir=tmp_path)
    assert "\n" not in str(exc.value)


@pytest.mark.usefixtures("no_pixels")
def test_repeatability_config_error_exits_2(tmp_path, capsys):
    cfg = tmp_path / "r.toml"
    cfg.write_text('[[records]]\nmodel = "lateral"\ncase = 5\nname = "f1"\n'
                   '[[methods]]\nmethod = "ls"\n[repeatability]\nrecords = "all"\n')
    assert main(["run", str(cfg)]) == 2
    err = capsys.readouterr().err
    assert "[repeatability]: needs records of at least two flights to compare, got 1 (f1;" in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


@pytest.mark.usefixtures("no_pixels")
def test_records_without_a_common_axis_are_refused(case5_record):
    lon = lon_sim.independent_longitudinal_record(duration=5.0)
    with pytest.raises(FlightIDError, match="excite no axis in common .*case5: lateral; .*: longitudinal"):
        repeatability_axes([case5_record, lon])
    idle = lon.copy()
    idle.data["de"] = idle.data["de"].iloc[0]
    idle.name = "idle"
    with pytest.raises(FlightIDError, match="record idle moves no control"):
        repeatability_axes([lon, idle])
    assert repeatability_axes([lon, lon]) == []


@pytest.mark.usefixtures("no_pixels")
def test_cli_writes_the_table_and_refuses_bad_input(two_flights, tmp_path, capsys):
    paths = []
    for method, flights in two_flights.items():
        for name, est in flights.items():
            p = tmp_path / f"{method}@{name}.json"
            p.write_text(to_json(est.to_dict()))
            paths.append(str(p))
    assert main(["repeatability", *paths, "-o", str(tmp_path / "r")]) == 0
    assert "ls: the stds" in capsys.readouterr().out
    table = pd.read_csv(tmp_path / "r" / "repeatability.csv")
    assert set(table["method"]) == {"ls", "oem"}
    assert "## Flight-to-flight repeatability" in (tmp_path / "r" / "repeatability.md").read_text()
    assert main(["repeatability", *paths, "-o", str(tmp_path / "r")]) == 2  # exists, no --force
    assert "use --force" in capsys.readouterr().err
    assert main(["repeatability", paths[0], "-o", str(tmp_path / "one")]) == 2
    err = capsys.readouterr().err
    assert "at least two flights" in err and len(err.strip().splitlines()) == 1


@pytest.mark.usefixtures("no_pixels")
def test_a_campaign_refuses_repeatability(tmp_path):
    from flightid.campaign import Campaign

    with pytest.raises(FlightIDError, match=r"\[repeatability\] is for flightid run") as exc:
        Campaign.from_dict(_run_data(tmp_path, records="all"), base_dir=tmp_path)
    assert "\n" not in str(exc.value)


@pytest.mark.usefixtures("no_pixels")
def test_run_pairs_flights_and_their_manoeuvres(tmp_path):
    """A run of two flights (flight = "A", "B") of an aileron manoeuvre and a combined one each:
    each flight estimated from both together and compared with the other; each manoeuvre alone
    with the other flight's of its kind, not with the other kind; the report says so."""
    recs = [{"model": "lateral", "case": c, "noise_pct": 2.0, "seed": s, "name": n, "flight": f}
            for c, s, n, f in ((1, 1, "a_ail", "A"), (5, 2, "a_both", "A"), (2, 3, "b_ail", "B"), (4, 4, "b_both", "B"))]
    data = {"output": str(tmp_path / "out"), "records": recs, "methods": [{"method": "ls"}],
            "repeatability": {"records": "all"}}
    res = run(Config.from_dict(data, base_dir=tmp_path), progress=False)
    assert set(res.per_flight["ls"]) == {"A", "B", "a_ail", "a_both", "b_ail", "b_both"}
    assert res.per_flight["ls"]["A"].record == ["a_ail", "a_both"]
    pairs = set(zip(res.repeatability["method"], res.repeatability["flight_a"], res.repeatability["flight_b"]))
    assert pairs == {("ls", "A", "B"), ("ls [manoeuvre da]", "a_ail", "b_ail"),
                     ("ls [manoeuvre da+dr]", "a_both", "b_both")}
    md = (tmp_path / "out" / "report.md").read_text()
    assert "pairs judged: A - B (flights)" in md and "a_ail - b_both: different manoeuvres (da; da+dr)" in md
    est = Estimate.from_dict(json.loads((tmp_path / "out" / "estimates" / "ls@A.json").read_text()))
    assert est.record == ["a_ail", "a_both"] and len(est.record_path) == 2
    # flightid repeatability on the written estimates: each flight's from its two manoeuvres, and
    # one manoeuvre of each kind; the same pairs, flight against flight
    files = [str(tmp_path / "out" / "estimates" / f"ls@{n}.json") for n in ("A", "B", "a_ail", "b_both")]
    assert main(["repeatability", *files, "-o", str(tmp_path / "rep")]) == 0
    table = pd.read_csv(tmp_path / "rep" / "repeatability.csv")
    assert set(zip(table["method"], table["flight_a"], table["flight_b"])) == {("ls", "A", "B")}
    md = (tmp_path / "rep" / "repeatability.md").read_text()
    assert "A/a_ail - B/b_both: different manoeuvres (da; da+dr), not compared" in md


@pytest.mark.usefixtures("no_pixels")
def test_one_flight_is_not_enough(tmp_path):
    data = _run_data(tmp_path, records="all")
    for r in data["records"]:
        r["flight"] = "same"
    with pytest.raises(FlightIDError, match="needs records of at least two flights to compare, got 1"):
        Config.from_dict(data, base_dir=tmp_path)


@pytest.mark.usefixtures("no_pixels")
def test_all_leaves_out_the_validation_records(tmp_path):
    data = _run_data(tmp_path, records="all")
    data["records"].append({"model": "lateral", "case": 4, "noise_pct": 2.0, "seed": 3, "name": "held"})
    data["validation"] = {"records": ["held"]}
    assert Config.from_dict(data, base_dir=tmp_path).repeatability == {"records": ["f1", "f2"]}
