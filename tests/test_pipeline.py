"""``flightid run`` / ``flightid demo``: whole-config validation before any work, a small run on
the 3-DOF model end to end, the shipped example configs parsed to what they say, the one
schema's rules (paths, case names, method options, old-format hints), and the demo's numbers
against the simulation's truth."""

from __future__ import annotations

import json
import re
import time
from pathlib import Path

import pandas as pd
import pytest

from flightid.errors import FlightIDError
from flightid.manoeuvres import preset
from flightid.records import LATERAL_PARAMETERS, Estimate
from flightid.runs import DEMO_CONFIG, Config, read_config, reduction_records, run
from flightid.simulation.lateral import simulate_lateral

REPO = Path(__file__).resolve().parents[1]
ATTAS_DIR = REPO.parent / "shared" / "reference" / "attas"

SMALL = """
title = "small run"
output = "{out}"

[[records]]
name = "c5"
model = "lateral"
case = 5
noise_pct = 1.0
seed = 2

[[methods]]
method = "ls"
"""


def _write(tmp_path, text, name="run.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


@pytest.fixture(scope="module")
def csv_record(tmp_path_factory):
    """A 3-DOF record (t = 0-15 s) as a plain CSV with a column map, for the csv importer."""
    d = tmp_path_factory.mktemp("csvrec")
    rec = simulate_lateral(preset("case1"))
    rec.data.to_csv(d / "flight.csv", index=False)
    cols = {c: c for c in rec.data.columns}
    (d / "map.json").write_text(json.dumps({"columns": cols, "aircraft": "ATTAS"}))
    return d


@pytest.mark.usefixtures("no_pixels")
def test_small_run_end_to_end(tmp_path):
    out = tmp_path / "out"
    cfg = read_config(_write(tmp_path, SMALL.format(out=out.as_posix())))
    res = run(cfg, progress=False)
    assert (out / "report.md").exists() and (out / "report.html").exists()
    assert (out / "records" / "c5.csv").exists() and (out / "run.json").exists()
    est = Estimate.read(out / "estimates" / "ls.json")
    assert est.record == "c5" and Path(est.record_path) == out / "records" / "c5.csv"
    truth = res.truth
    assert truth is not None and truth["Cl_p"] == pytest.approx(-0.978)
    assert est.value("Cl_p") == pytest.approx(truth["Cl_p"], rel=0.02)
    assert est.value("Cn_dr") == pytest.approx(truth["Cn_dr"], rel=0.02)
    csv = pd.read_csv(out / "parameters.csv", index_col=0)
    assert list(csv.index) == list(LATERAL_PARAMETERS) and csv["ls"].notna().all()
    # refuse to overwrite, before any work
    t0 = time.perf_counter()
    with pytest.raises(FlightIDError, match="exists; use --force"):
        run(cfg, progress=False)
    assert time.perf_counter() - t0 < 1.0


@pytest.mark.parametrize("patch, message", [
    ({"model": "lateral", "case": 5, "speed_kts": "fast"}, "speed_kts must be a number"),
    ({"model": "lateral", "case": 9}, "unknown manoeuvre preset"),
    ({"model": "wind-tunnel", "case": 5}, "unknown model"),
    ({"model": "lateral", "case": 5, "colour": "red"}, "unknown key 'colour'"),
    ({"path": "missing/flight.mat", "format": "attas"}, "record file not found"),
    ({"model": "lateral", "case": 5, "path": "flight.mat"}, "give either model/case"),
    ({"model": "lateral"}, "needs case = 1..7"),
    ({"model": "lateral", "case": 5, "noise_pct": 120}, "noise_pct must be between 0 and 100"),
    ({"model": "jsbsim", "case": 5, "nonlinear": {"Cn_beta3": "big"}}, "nonlinear must be a table of cubic terms"),
    ({"model": "lateral", "case": 5, "sensors": "perfect"}, "neither a preset"),
])
def test_bad_records_fail_in_one_line(tmp_path, patch, message):
    data = {"output": str(tmp_path / "o"), "records": [patch], "methods": [{"method": "ls"}]}
    with pytest.raises(FlightIDError, match=message) as exc:
        Config.from_dict(data, base_dir=tmp_path)
    assert "\n" not in str(exc.value)


@pytest.mark.parametrize("section, message", [
    ({"methods": [{"method": "kalman"}]}, "unknown method 'kalman'"),
    ({"methods": [{"method": "ls", "neurons": 4}]}, "unknown ls option 'neurons'"),
    ({"methods": [{"method": "ls"}, {"method": "ls"}]}, "label 'ls' used twice"),
    ({"methods": []}, "no \\[\\[methods\\]\\]"),
    ({"reconstruction": {"delays": True}}, "unknown reconstruction option 'delays'"),
    ({"reference": {"values": {"Cl_pp": 1.0}}}, "unknown parameter 'Cl_pp'"),
    ({"reference": {"file": "nowhere.json"}}, "reference file not found"),
    ({"reference": {"builtin": "attas-999"}}, "unknown builtin reference"),
    ({"outputs": "x"}, "unknown key 'outputs'"),
])
def test_bad_sections_fail_in_one_line(tmp_path, section, message):
    data = {"output": str(tmp_path / "o"), "records": [{"model": "lateral", "case": 5}], "methods": [{"method": "ls"}]}
    data.update(section)
    with pytest.raises(FlightIDError, match=message):
        Config.from_dict(data, base_dir=tmp_path)


def test_window_outside_the_record_fails_before_the_estimators(tmp_path, csv_record, monkeypatch):
    text = f"""
output = "{(tmp_path / 'o').as_posix()}"
[[records]]
name = "flight"
path = "{(csv_record / 'flight.csv').as_posix()}"
format = "csv"
column_map = "{(csv_record / 'map.json').as_posix()}"
windows = [[1.0, 6.0], [10.0, 40.0]]
[[methods]]
method = "ls"
"""
    cfg = read_config(_write(tmp_path, text))
    import flightid.estimators as E

    def no_estimation(*a, **k):
        raise AssertionError("an estimator was built before the windows were checked")

    monkeypatch.setattr(E, "make_estimator", no_estimation)
    with pytest.raises(FlightIDError, match=r"window 10-40 s is outside flight.csv \(t = 0-15 s\)"):
        run(cfg, progress=False)
    assert not (tmp_path / "o" / "report.md").exists()


def test_windows_cut_real_records(tmp_path, csv_record):
    text = f"""
output = "{(tmp_path / 'o').as_posix()}"
[[records]]
name = "flight"
path = "flight.csv"
column_map = "map.json"
windows = [[1.0, 6.0], [8.0, 14.0]]
[[methods]]
method = "ls"
"""
    cfg = read_config(_write(csv_record, text, "windows.toml"))
    recs, use = reduction_records(cfg.single())
    assert [r.name for r in recs] == ["flight_1", "flight_2"] and use == [True, True]
    assert recs[0].t[0] == pytest.approx(1.0) and recs[0].t[-1] == pytest.approx(6.0)
    assert recs[1].t[0] == pytest.approx(8.0) and recs[1].t[-1] == pytest.approx(14.0)


def test_cli_run_bad_config_is_one_line_and_quick(tmp_path, cli):
    cfg = _write(tmp_path, SMALL.format(out=(tmp_path / "o").as_posix()).replace('method = "ls"', 'method = "lsq"'))
    t0 = time.perf_counter()
    r = cli("run", cfg)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("flightid: error:") and "unknown method 'lsq'" in lines[0]
    assert time.perf_counter() - t0 < 30
    assert not (tmp_path / "o").exists()


#: What each shipped run config says: records (name, model or file, case, noise, sensors, seed,
#: windows, estimate), method labels with their options, reconstruction options, reference.
SHIPPED = {
    "attas_ailrud1.toml": {
        "records": [("elv1", "fAttasElv1.mat", "attas", [], False),
                    ("ailrud1", "fAttasAilRud1.mat", "attas", [(50.08, 80.04), (110.16, 140.16)], True)],
        "names": ["elv1", "ailrud1_1", "ailrud1_2"],
        "methods": {"ls": ("ls", {}), "oem": ("oem", {"start": "ls"}), "fem": ("fem", {"start": "ls"}),
                    "delta-refined": ("delta-refined", {}), "delta-paper": ("delta-paper", {})},
        "reconstruction": {"estimate_delays": True, "min_delay": -0.2}, "reference": "ATTAS 160 kn (paper Ref. 9)"},
    "attas_all.toml": {
        "records": [("elv1", "fAttasElv1.mat", "attas", [], True),
                    ("ailrud1", "fAttasAilRud1.mat", "attas", [(50.08, 80.04), (110.16, 140.16)], True)],
        "names": ["elv1", "ailrud1_1", "ailrud1_2"],
        "methods": {"ls": ("ls", {"axis": "auto"}), "oem": ("oem", {"axis": "auto", "start": "ls"}),
                    "fem": ("fem", {"axis": "auto", "start": "ls"}),
                    "delta-refined": ("delta-refined", {"axis": "auto"}),
                    "delta-paper": ("delta-paper", {"axis": "auto"})},
        "reconstruction": {"estimate_delays": True, "min_delay": -0.2}, "reference": "ATTAS 160 kn (paper Ref. 9)"},
    "attas_disagreement.toml": {
        "records": [("elv1", "fAttasElv1.mat", "attas", [], False),
                    ("ailrud1", "fAttasAilRud1.mat", "attas", [(50.08, 80.04), (110.16, 140.16)], True)],
        "names": ["elv1", "ailrud1_1", "ailrud1_2"],
        "methods": {"ls": ("ls", {}), "oem": ("oem", {"start": "ls"}),
                    "delta-refined": ("delta-refined", {}), "delta-paper": ("delta-paper", {})},
        "reconstruction": {"estimate_delays": True, "min_delay": -0.2}, "reference": "ATTAS 160 kn (paper Ref. 9)",
        "validation": {"records": ["ailrud1_2"], "biases": "default"}},
    "attas_elv1.toml": {
        "records": [("elv1", "fAttasElv1.mat", "attas", [], True)],
        "methods": {"ls": ("ls", {"axis": "longitudinal"}), "oem": ("oem", {"axis": "longitudinal", "start": "ls"}),
                    "delta-refined": ("delta-refined", {"axis": "longitudinal"}),
                    "delta-paper": ("delta-paper", {"axis": "longitudinal"})},
        "reconstruction": {"estimate_delays": True, "min_delay": -0.2}},
    "jsbsim_case5.toml": {
        "records": [("case5", "jsbsim", "case5", 0.0, "default", 1)],
        "methods": {"ls": ("ls", {}), "oem": ("oem", {"start": "ls"}),
                    "delta-paper": ("delta-paper", {}), "delta-refined": ("delta-refined", {})},
        "reconstruction": {"estimate_delays": True, "max_delay": 0.4}},
    "jsbsim_proof.toml": {
        "records": [("case5", "jsbsim", "case5", 0.0, "default", 1), ("elv3211", "jsbsim", "elv3211", 0.0, "default", 2),
                    ("combined", "jsbsim", "combined", 0.0, "clean", 3)],
        "methods": {"ls": ("ls", {}), "oem": ("oem", {"start": "ls"})}, "reconstruction": {},
        "proof_of_match": {"records": ["combined"], "segments": None, "base": "ATTAS"}},
    "paper_case4.toml": {
        "records": [("case4", "lateral", "case4", 0.0, None, 0)],
        "methods": {"delta-paper": ("delta-paper", {}), "oem": ("oem", {"start": "ls"}), "ls": ("ls", {})}},
    "paper_case5.toml": {
        "records": [("case5", "lateral", "case5", 0.0, None, 0)],
        "methods": {"delta-paper": ("delta-paper", {"seed": 0}),
                    "delta-refined": ("delta-refined", {}), "oem": ("oem", {"start": "ls"}),
                    "ls": ("ls", {})}},
    "paper_case7.toml": {
        "records": [("case7", "lateral", "case7", 5.0, None, 7)],
        "methods": {"delta-paper": ("delta-paper", {}), "delta-refined": ("delta-refined", {}),
                    "oem": ("oem", {"start": "ls"}), "ls": ("ls", {})}},
}


def test_every_shipped_config_has_expectations():
    assert sorted(p.name for p in (REPO / "tools" / "configs").glob("*.toml")) == sorted(SHIPPED)


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_shipped_configs_validate(name):
    path = REPO / "tools" / "configs" / name
    want = SHIPPED[name]
    if "shared/reference/attas" in path.read_text() and not ATTAS_DIR.exists():
        pytest.skip("ATTAS reference records not present beside the repository")
    cfg = read_config(path)
    red = cfg.single()
    assert len(red.records) == len(want["records"])
    for spec, exp in zip(red.records, want["records"]):
        if spec.simulated:
            assert (spec.name, spec.source["model"], spec.source["case"], spec.source["noise_pct"], spec.sensors,
                    spec.seed) == exp
            assert spec.source["speed_kts"] == 160.0 and spec.source["altitude_ft"] == 16000.0
        else:  # a path relative to the config file, resolved to the file beside the repository
            name_, file, fmt, windows, estimate = exp
            assert (spec.name, Path(spec.source["path"]).name, spec.source["format"], spec.windows, spec.estimate) \
                == (name_, file, fmt, windows, estimate)
            assert Path(spec.source["path"]) == (ATTAS_DIR / file).resolve() and Path(spec.source["path"]).exists()
    assert red.record_names() == want.get("names", [r[0] for r in want["records"]])
    assert {m.label: (m.method, m.options) for m in cfg.methods} == want["methods"]
    assert [m.label for m in cfg.methods] == list(want["methods"])  # in the file's order
    assert cfg.reconstruction == want.get("reconstruction")
    assert (cfg.reference or {}).get("label") == want.get("reference")
    assert cfg.validation == want.get("validation")
    assert cfg.proof_of_match == want.get("proof_of_match")
    assert cfg.output == Path(f"flightid-{path.stem.replace('_', '-')}")


def test_demo_config_is_jsbsim_case5_written_out():
    """tools/configs/jsbsim_case5.toml says it is what the demo runs: the same reduction and methods."""
    demo, shipped = Config.from_dict(DEMO_CONFIG, source="demo"), read_config(REPO / "tools" / "configs" / "jsbsim_case5.toml")
    assert [m.to_dict() for m in demo.methods] == [m.to_dict() for m in shipped.methods]
    assert demo.single().to_dict() == shipped.single().to_dict()
    from flightid.reconstruction import FlightPathReconstruction

    assert demo.reconstruction == {} and shipped.reconstruction["max_delay"] == 0.4  # the defaults, written out
    assert vars(FlightPathReconstruction(**demo.reconstruction)) == vars(FlightPathReconstruction(**shipped.reconstruction))


#: The demo's accuracy against the JSBSim truth (measured: median |error| ls 0.87 %, oem 0.42 %,
#: delta-paper 3.6 %, delta-refined 0.31 %; the main derivatives within 1.2 % by ls, 0.5 % by
#: oem and delta-refined, 4.9 % by delta-paper), with margins for another platform's rounding.
DEMO_MEDIAN_ERROR_PCT = {"ls": 1.5, "oem": 0.8, "delta-paper": 5.0, "delta-refined": 0.8}
DEMO_MAIN = ("Cy_beta", "Cl_beta", "Cl_p", "Cl_da", "Cn_beta", "Cn_r", "Cn_dr")
DEMO_MAIN_ERROR_PCT = {"ls": 2.0, "oem": 1.5, "delta-paper": 6.0, "delta-refined": 1.5}


@pytest.mark.slow
def test_full_demo(tmp_path, cli):
    from flightid.aircraft import attas_derivatives

    t0 = time.perf_counter()
    r = cli("demo", "-o", tmp_path / "demo", timeout=600)
    elapsed = time.perf_counter() - t0
    assert r.returncode == 0, r.stderr
    out = tmp_path / "demo"
    for f in ("report.md", "report.html", "parameters.png", "coefficients_case5.png", "output_fit_case5.png",
              "inputs_case5.png", "delta_delta-paper_Cl.png", "delta_delta-refined_Cl.png"):
        assert (out / f).exists(), f
    csv = pd.read_csv(out / "parameters.csv", index_col=0)
    truth = csv["truth"].to_dict()  # the JSBSim tables along the record's own airspeed history
    assert truth == pytest.approx(attas_derivatives(160.0), rel=5e-3, abs=1e-6)  # it stays near 160 kn
    summary = pd.read_csv(out / "summary.csv", index_col=0)
    for lab, limit in DEMO_MEDIAN_ERROR_PCT.items():
        assert csv[lab].notna().all(), lab
        assert summary.loc[lab, "median |error| %"] < limit, lab
        for p in DEMO_MAIN:
            assert abs(csv.loc[p, lab] / truth[p] - 1) < DEMO_MAIN_ERROR_PCT[lab] / 100, (lab, p)
        assert min(summary.loc[lab, c] for c in ("R2 Cy", "R2 Cl", "R2 Cn")) > 0.99
    # what it prints is what it wrote: the table's Cl_p row holds the truth and each estimate
    row = next(line for line in r.stdout.splitlines() if line.startswith("Cl_p"))
    printed = [float(x) for x in re.sub(r"\([^)]*\)", " ", row).split()[1:6]]
    assert printed == pytest.approx([truth["Cl_p"]] + [csv.loc["Cl_p", lab] for lab in
                                                        ("ls", "oem", "delta-paper", "delta-refined")], abs=6e-5)
    assert "report:" in r.stdout
    files = [p for p in out.rglob("*") if p.is_file()]
    assert all(p.stat().st_size > 0 for p in files)
    assert not [p for p in files if p.name.endswith(".tmp")]  # every output written atomically
    assert elapsed < 240


@pytest.mark.slow
@pytest.mark.skipif(not ATTAS_DIR.exists(), reason="ATTAS reference records not present beside the repository")
def test_attas_window_outside_the_record_via_cli(tmp_path, cli):
    text = (REPO / "tools" / "configs" / "attas_ailrud1.toml").read_text()
    text = text.replace("[110.16, 140.16]", "[110.16, 150.0]").replace("../../../shared", ATTAS_DIR.parents[1].as_posix())
    text = text.replace('output = "flightid-attas-ailrud1"', f'output = "{(tmp_path / "o").as_posix()}"')
    r = cli("run", _write(tmp_path, text))
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert "window 110.16-150 s is outside fAttasAilRud1.mat" in lines[0]
    assert not (tmp_path / "o").exists()


def test_reconstruction_section_against_the_true_sensor_errors():
    from types import SimpleNamespace

    from flightid.report.reconstruction import reconstruction_section

    recon = SimpleNamespace(bias={"ay": -0.042, "beta": 0.01}, scale={"beta": 1.03}, delay={"beta": 0.12, "V": 0.0},
                            std={"bias": {"ay": 0.01, "beta": float("nan")}, "scale": {}, "delay": {}})
    rec = simulate_lateral(preset("case5"))
    rec.meta["sensor_truth"] = {"bias": {"ay": -0.04, "beta": -0.004}, "scale": {"beta": 1.04}, "delay": {"beta": 0.12}}
    table = reconstruction_section(recon, [rec]).blocks[1]
    rows = {r[0]: r for r in table.rows}
    assert rows["bias ay"][2:] == ["-0.042", "0.01", "-0.04", "-0.002"]
    assert rows["bias beta"][3] == "–" and rows["bias beta"][5] == "+0.014"
    assert rows["scale beta"][4:] == ["+1.04", "-0.01"]
    assert rows["delay V"][4:] == ["+0", "+0"]


# ---- the one schema ------------------------------------------------------------------------
def test_path_is_a_contract_record_or_a_raw_file_by_content(tmp_path, csv_record):
    """The same key reads a contract record (sidecar, contract columns), imports a mapped CSV,
    and refuses a CSV that is neither with the hint what to add."""
    rec = simulate_lateral(preset("case5"), noise_pct=1.0, seed=4)
    rec.write(tmp_path / "flight")
    base = {"output": str(tmp_path / "o"), "methods": ["ls"]}
    cfg = Config.from_dict({**base, "records": [{"path": "flight.csv"}]}, base_dir=tmp_path)
    spec = cfg.single().records[0]
    assert spec.source["format"] == "record" and spec.name == "flight"
    got, _ = reduction_records(cfg.single())
    from flightid.records import FlightRecord

    assert got[0].data.equals(FlightRecord.read(tmp_path / "flight.csv").data) and got[0].name == "flight"
    assert got[0].meta["truth"] == rec.meta["truth"]
    stem = Config.from_dict({**base, "records": [{"path": "flight"}]}, base_dir=tmp_path).single().records[0]
    assert stem.source == spec.source
    mapped = Config.from_dict({**base, "records": [{"path": "flight.csv", "column_map": "map.json"}]},
                              base_dir=csv_record).single().records[0]
    assert mapped.source["format"] == "csv" and mapped.source["column_map"] == str(csv_record / "map.json")
    with pytest.raises(FlightIDError, match="has no sidecar flight.json, so it is no contract record; to import a "
                                            "raw file give column_map"):
        Config.from_dict({**base, "records": [{"path": "flight.csv"}]}, base_dir=csv_record)
    (tmp_path / "odd.csv").write_text("t,V,wibble\n0,1,2\n")
    (tmp_path / "odd.json").write_text("{}")
    with pytest.raises(FlightIDError, match="column 'wibble' is no contract channel"):
        Config.from_dict({**base, "records": [{"path": "odd.csv"}]}, base_dir=tmp_path)


def test_case_number_or_name_and_seed_placeholder_in_a_run(tmp_path):
    base = {"output": str(tmp_path / "o"), "methods": [{"method": "delta-paper", "seed": "$seed"}]}
    a = Config.from_dict({**base, "records": [{"model": "lateral", "case": 5, "seed": 3}]})
    b = Config.from_dict({**base, "records": [{"model": "lateral", "case": "case5", "seed": 3}]})
    assert a.single().to_dict() == b.single().to_dict() and a.single().records[0].name == "case5"
    assert a.methods[0].options_for(a.single().seed) == {"seed": 3}


def test_a_run_is_one_reduction_a_grid_is_a_campaign(tmp_path):
    cfg = Config.from_dict({"grid": {"case": [5, 7]}, "methods": ["ls"]})
    assert len(cfg.reductions) == 2
    with pytest.raises(FlightIDError, match="describes 2 separate data reductions.*flightid campaign"):
        run(cfg, output=tmp_path / "o", progress=False)
    assert not (tmp_path / "o").exists()
    from flightid.campaign import Campaign

    one = Campaign.from_toml(REPO / "tools" / "configs" / "paper_case5.toml")  # a run config is a 1-point campaign
    assert len(one.ids) == 1 and [m.label for m in one.methods] == ["delta-paper", "delta-refined", "oem", "ls"]


def test_a_window_is_window_not_start_end(tmp_path, csv_record):
    """No old spellings (docs/CONVENTIONS.md, glossary): start/end of a record is an unknown key."""
    data = {"output": str(tmp_path / "o"), "methods": ["ls"],
            "records": [{"path": "flight.csv", "column_map": "map.json", "start": 1.0, "end": 6.0}]}
    with pytest.raises(FlightIDError, match="unknown key 'start'"):
        Config.from_dict(data, base_dir=csv_record)
    data["records"][0] = {"path": "flight.csv", "column_map": "map.json", "window": [1.0, 6.0]}
    assert Config.from_dict(data, base_dir=csv_record).single().records[0].windows == [(1.0, 6.0)]


def _run_shipped(name: str, out: Path):
    return run(read_config(REPO / "tools" / "configs" / name), output=out, progress=False)


@pytest.fixture(scope="module")
def attas_elv1_run(tmp_path_factory):
    if not ATTAS_DIR.exists():
        pytest.skip("ATTAS reference records not present beside the repository")
    return _run_shipped("attas_elv1.toml", tmp_path_factory.mktemp("elv1") / "o")


#: fAttasElv1 (measured on the reconstructed record: CL_alpha 5.31-5.59 /rad, Cm_alpha -0.98..-1.03,
#: Cm_q -24.3..-25.4, Cm_de -1.46..-1.52 across ls, oem, delta refined and paper, each within 3 %
#: of the methods' median), judged with margins by the physics of a stable transport aircraft.
ELV1_RANGES = {"CL_alpha": (4.0, 6.5), "CL_de": (0.1, 1.0), "CD_0": (0.02, 0.06), "Cm_alpha": (-1.5, -0.5),
               "Cm_q": (-40.0, -10.0), "Cm_de": (-2.0, -1.0)}
ELV1_STRONG = ("CL_alpha", "Cm_alpha", "Cm_q", "Cm_de")
ELV1_LABELS = ("ls", "oem", "delta-refined", "delta-paper")


@pytest.mark.slow
def test_attas_elv1_longitudinal_physics(attas_elv1_run):
    res = attas_elv1_run
    est = dict(zip(res.labels, res.estimates))
    assert tuple(est) == ELV1_LABELS
    for lab, e in est.items():
        assert e.diagnostics["axes"] == ["longitudinal"], lab
        assert not [p for p in e.parameters if p.startswith(("Cy_", "Cl_", "Cn_"))], lab
        for p, (lo, hi) in ELV1_RANGES.items():
            assert lo < e.value(p) < hi, (lab, p, e.value(p))
        # a Delta network trained by output error fits the outputs, not the coefficients, and may
        # take up a sharp feature of this flight in Cm's coefficient fit
        cm_fit = 0.85 if e.diagnostics.get("training") == "output error" else 0.95
        assert e.fit["CL"]["R2"] > 0.99 and e.fit["Cm"]["R2"] > cm_fit and e.fit["CD"]["R2"] > 0.85, (lab, e.fit)
        if e.diagnostics.get("training") == "output error":
            for o, f in e.diagnostics["outputs_fit"].items():
                assert o == "h" or (f["R2"] > 0.94 and f["theil_u"] < 0.1), (lab, o, f)
    for p in ELV1_STRONG:  # the methods agree within their spread
        values = [est[lab].value(p) for lab in ELV1_LABELS]
        median = float(pd.Series(values).median())
        assert all(abs(v / median - 1) < 0.08 for v in values), (p, values)
        ls, oem = est["ls"], est["oem"]
        assert abs(ls.value(p) - oem.value(p)) < 3 * (ls.std(p) ** 2 + oem.std(p) ** 2) ** 0.5, p
    oem = est["oem"]
    assert oem.diagnostics["converged"]
    fit = oem.diagnostics["outputs_fit"]
    for o in ("V", "alpha", "q", "theta", "ax", "az", "qdot"):  # measured: R2 0.968 (ax) to 0.997
        assert fit[o]["R2"] > 0.94 and fit[o]["theil_u"] < 0.1, (o, fit[o])
    rec = res.records[0]
    assert 120 < rec["V"].mean() < 135 and 4500 < rec["h"].mean() < 5200  # 250 kn TAS at 16,000 ft
    md = (res.output / "report.md").read_text()
    assert "longitudinal outputs" in md and "not drawn" not in md
    # refined Delta trains by equation error (delta-oe is the output-error-trained method): its
    # histograms' caption names the bootstrap spread, never the Laplace std
    assert "Laplace std (the networks trained by output error)" not in md
    assert "delta-refined: Cm derivatives: the bootstrap networks' values, whose spread is the std" in md
    assert (res.output / "output_fit_elv1_longitudinal.png").exists()


@pytest.mark.slow
@pytest.mark.skipif(not ATTAS_DIR.exists(), reason="ATTAS reference records not present beside the repository")
def test_attas_all_three_manoeuvres_both_axes(tmp_path):
    """axis = "auto" over the three reconstructed manoeuvres: the elevator record on the
    longitudinal axis, the aileron and rudder windows on the lateral one; each axis's
    estimate is the fit of that axis on its records alone."""
    from flightid.estimators import LeastSquares

    res = _run_shipped("attas_all.toml", tmp_path / "o")
    est = dict(zip(res.labels, res.estimates))
    recs = {r.name: r for r in res.records}
    for lab, e in est.items():
        assert e.diagnostics["axes"] == ["lateral", "longitudinal"], lab
        sel = e.diagnostics["axis_selection"]
        for phrase in ("elv1: longitudinal (", "ailrud1_1: lateral (", "ailrud1_2: lateral ("):
            assert phrase in sel, (lab, sel)
        for p, (lo, hi) in ELV1_RANGES.items():
            assert lo < e.value(p) < hi, (lab, p, e.value(p))
        for p in ("Cl_beta", "Cl_p", "Cl_da", "Cn_r", "Cn_dr", "Cy_beta"):
            assert e.value(p) < 0, (lab, p)
        assert e.value("Cn_beta") > 0 and e.value("Cl_r") > 0, lab
        assert e.diagnostics["axis_records"] == {"lateral": ["ailrud1_1", "ailrud1_2"], "longitudinal": ["elv1"]}
    figures = {p.name for p in res.output.glob("*.png")}  # each axis drawn on the records it was fitted on
    assert {"output_fit_elv1_longitudinal.png", "output_fit_ailrud1_1.png", "coefficients_ailrud1_2.png"} <= figures
    assert not {"output_fit_elv1.png", "coefficients_ailrud1_1_longitudinal.png", "inputs_elv1.png"} & figures
    both = est["ls"]
    lat = LeastSquares(axis="lateral").fit([recs["ailrud1_1"], recs["ailrud1_2"]])
    lon = LeastSquares(axis="longitudinal").fit([recs["elv1"]])
    for part in (lat, lon):
        for p, v in part.values().items():
            assert both.value(p) == pytest.approx(v, rel=1e-9, abs=1e-12), p
