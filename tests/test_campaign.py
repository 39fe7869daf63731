"""Monte-Carlo campaigns on Dask: config validation, pure runs, failures in the table,
resume without recomputation, the same numbers on any worker, and the summary statistics."""

from __future__ import annotations

import json
import logging
import math
import re
import statistics
from pathlib import Path

import pytest

from flightid.aircraft import attas_derivatives
from flightid.campaign import Campaign, build_table, execute_run, read_results, reproducible_part, summarize
from flightid.cli import main
from flightid.errors import FlightIDError
from flightid.manoeuvres import preset
from flightid.records import LATERAL_PARAMETERS
from flightid.simulation import simulate

SMALL = """
title = "test"
[grid]
model = "lateral"
case = "case5"
noise_pct = [1.0, 5.0]
seed = {start = 0, stop = 4}
[[runs]]
case = "case5"
speed_kts = 700.0
noise_pct = 1.0
[[methods]]
method = "ls"
"""


@pytest.fixture(scope="module")
def scheduler():
    """A 2-worker cluster started here; campaigns are submitted to it by its TCP address, so
    the tasks and results go over the wire as to a remote cluster. Its workers are threads of
    this process: worker processes would each import flightid and load its compiled code
    again, most of these tests' time. The local cluster of worker processes is tested by
    ``test_cli_local_cluster_two_workers_same_numbers_as_scheduler``, which compares its
    numbers with this cluster's. dask.distributed is imported here, not at collection: the
    tests without a cluster need not load it in every test worker."""
    distributed = pytest.importorskip("distributed")
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False, protocol="tcp://",
                                       dashboard_address=None, silence_logs=logging.CRITICAL)
    yield cluster.scheduler_address
    cluster.close()


def write(tmp_path: Path, text: str, name="c.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


# ---- configuration ---------------------------------------------------------------------
@pytest.mark.usefixtures("no_pixels")
def test_grid_expands_in_order_with_seed_ranges(tmp_path):
    campaign = Campaign.from_toml(write(tmp_path, SMALL))
    runs = [r.records[0] for r in campaign.reductions]
    assert campaign.name == "test"
    assert len(runs) == 2 * 4 + 1
    assert [r.source["noise_pct"] for r in runs[:8]] == [1.0] * 4 + [5.0] * 4
    assert [r.seed for r in runs[:4]] == [0, 1, 2, 3]
    assert runs[-1].source["speed_kts"] == 700.0
    assert [m.label for m in campaign.methods] == ["ls"]


@pytest.mark.parametrize("text, message", [
    (SMALL.replace("[grid]", "[grid]\nnoise = 1"), "[grid]: unknown key 'noise'"),
    (SMALL.replace('method = "ls"', 'method = "ridge"'), "unknown method 'ridge'"),
    (SMALL.replace('case = "case5"\nnoise', 'case = "case9"\nnoise'), "unknown manoeuvre preset 'case9'"),
    (SMALL.replace("stop = 4", "stop = 0"), "seed range 0..0"),
    (SMALL.replace('model = "lateral"', 'model = "x15"'), "unknown model 'x15'"),
    (SMALL.replace("[[runs]]\ncase", "[[runs]]\nwibble = 1\ncase"), "unknown key 'wibble'"),
    (SMALL.replace('title = "test"', '[campain]\nname = "test"'), "unknown key 'campain'"),
    (SMALL.replace('title = "test"', '[campaign]\nname = "test"'), "[campaign] is gone: write title ="),
    (SMALL.replace('method = "ls"', 'method = "ls"\nmode = "paper"'), "unknown ls option 'mode'"),
    (SMALL.replace("noise_pct = [1.0, 5.0]", "noise_pct = [1.0, -5.0]"), "noise_pct must be between"),
    (SMALL.replace("speed_kts = 700.0\nnoise_pct = 1.0", "noise_pct = 5.0\nseed = 2"), "appears twice"),
    (SMALL + "[[runs]]\npath = 'nowhere/*.csv'\n", "no record matches 'nowhere/*.csv'"),
    ("[grid]\ncase = 'case5'\n", "no [[methods]]"),
    ("[grid\ncase = 'case5'\n", "not valid TOML"),
    (SMALL + "[[records]]\ncase = 5\n", "give [[records]] (one reduction of those records together) or [grid]"),
    ("[[records]]\npath = 'f/*.csv'\n[[methods]]\nmethod = 'ls'\n", "[[records]] are reduced together"),
    ("[[records]]\ncase = 5\nseed = {start = 0, stop = 3}\n[[methods]]\nmethod = 'ls'\n", "write [[runs]]"),
    (SMALL.replace("noise_pct = 1.0\n[[methods]]", "noise_pct = 1.0\nwindows = [[0, 5]]\n[[methods]]"),
     "unknown key 'windows'"),
])
@pytest.mark.usefixtures("no_pixels")
def test_bad_config_is_one_line_error(tmp_path, text, message):
    with pytest.raises(FlightIDError, match=re.escape(message)) as exc:
        Campaign.from_toml(write(tmp_path, text))
    assert "\n" not in str(exc.value)


@pytest.mark.usefixtures("no_pixels")
def test_cli_bad_config_exits_2_before_starting(tmp_path, capsys):
    cfg = write(tmp_path, SMALL.replace('method = "ls"', 'method = "ridge"'))
    assert main(["campaign", str(cfg), "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("flightid: error:") and "ridge" in err and "\n" not in err
    assert not (tmp_path / "out").exists()


# ---- one run -------------------------------------------------------------------------------
@pytest.mark.usefixtures("no_pixels")
def test_run_is_pure_and_matches_a_direct_estimate(tmp_path):
    campaign = Campaign.from_dict({"runs": [{"case": "case5", "noise_pct": 1.0, "seed": 3}], "methods": ["ls"]})
    args = (campaign.ids[0], campaign.task(0))
    a, b = execute_run(*args), execute_run(*args)
    assert a["status"] == "ok" and a["estimates"][0]["rows"] == b["estimates"][0]["rows"]
    # the same numbers as simulating and estimating by hand
    from flightid.estimators import make_estimator

    est = make_estimator("ls").fit(simulate(preset("case5"), "lateral", noise_pct=1.0, seed=3))
    rows = {r["parameter"]: r for r in a["estimates"][0]["rows"]}
    truth = attas_derivatives(160.0)
    assert list(rows) == list(LATERAL_PARAMETERS)
    for p in LATERAL_PARAMETERS:
        assert rows[p]["estimate"] == est.value(p) and rows[p]["std"] == est.std(p)
        assert rows[p]["truth"] == truth[p]
        assert rows[p]["error"] == pytest.approx(est.value(p) - truth[p], abs=1e-15)
    assert rows["Cl_p"]["fit_R2"] > 0.99


@pytest.mark.usefixtures("no_pixels")
def test_failures_are_results_not_exceptions():
    campaign = Campaign.from_dict({"runs": [{"case": "case5", "speed_kts": 700.0}, {"case": "case5", "duration": 0.4}],
                                   "methods": ["ls"]})
    sim = execute_run(campaign.ids[0], campaign.task(0))
    assert sim["status"] == "failed" and sim["stage"] == "simulation" and "700 kn" in sim["message"]
    short = execute_run(campaign.ids[1], campaign.task(1))  # 11 samples: too few for ls
    assert short["status"] == "failed" and short["stage"] == "estimate" and "too few samples" in short["message"]
    table = build_table([sim, short])
    assert list(table["status"]) == ["failed", "failed"] and list(table["parameter"]) == ["", ""]
    assert "700 kn" in table["message"].iloc[0]


# ---- summary statistics ------------------------------------------------------------------
def _fake_result(i, errors, stds, truth=-1.0, noise=1.0):
    rows = [{"parameter": "Cl_p", "estimate": truth + e, "std": s, "truth": truth, "error": e, "identifiable": True,
             "fit_R2": None, "fit_residual_std": None, "warnings": "", "diagnostics": "{}"}
            for e, s in [(errors[i], stds[i])]]
    return {"run_id": f"r{i}-{noise}", "spec": {"kind": "simulation", "model": "lateral", "case": "case5",
                                                "noise_pct": noise, "seed": i},
            "methods": [{"method": "ls", "label": "ls", "options": {}}], "status": "ok", "stage": "", "message": "",
            "estimates": [{"method": "ls", "estimator": "ls", "options": "{}", "status": "ok", "message": "",
                           "rows": rows}], "timing": {}, "worker": "w"}


@pytest.mark.usefixtures("no_pixels")
def test_summary_statistics_against_hand_computation():
    errors, stds = [0.1, -0.1, 0.25, 0.0, 0.05], [0.1, 0.1, 0.1, 0.12, 0.08]
    results = [_fake_result(i, errors, stds) for i in range(5)]
    failed = {**_fake_result(9, [0] * 10, [0] * 10), "status": "failed", "stage": "simulation",
              "message": "boom", "estimates": []}
    other = [_fake_result(i, [0.5, -0.5], [1.0, 1.0], noise=5.0) for i in range(2)]
    s = summarize(build_table(results + [failed] + other))
    assert list(s["noise_pct"]) == [1.0, 5.0]
    row = s.iloc[0]
    spread = statistics.stdev([-1.0 + e for e in errors])
    assert row["runs"] == 5 and row["failed_runs"] == 1
    assert row["bias"] == pytest.approx(statistics.fmean(errors))
    assert row["rms_error"] == pytest.approx(math.sqrt(sum(e * e for e in errors) / 5))
    assert row["median_abs_error"] == pytest.approx(0.1)
    assert row["spread"] == pytest.approx(spread)
    assert row["mean_std"] == pytest.approx(0.1)
    assert row["honesty_ratio"] == pytest.approx(0.1 / spread)
    assert row["within_2std"] == pytest.approx(4 / 5)  # 0.25 > 2 * 0.1
    assert s.iloc[1]["honesty_ratio"] == pytest.approx(1.0 / math.sqrt(0.5))


@pytest.mark.usefixtures("no_pixels")
def test_identical_estimates_have_no_honesty_ratio():
    results = [_fake_result(i, [0.01] * 3, [0.1] * 3) for i in range(3)]
    row = summarize(build_table(results)).iloc[0]
    assert row["spread"] == 0.0 and math.isnan(row["honesty_ratio"]) and row["within_2std"] == 1.0


# ---- campaigns on Dask -------------------------------------------------------------------
@pytest.mark.usefixtures("no_pixels")
@pytest.mark.slow
def test_campaign_on_a_scheduler_resume_and_force(tmp_path, scheduler):
    campaign = Campaign.from_toml(write(tmp_path, SMALL))
    out = tmp_path / "out"
    first = campaign.run(out, scheduler=scheduler, progress=False)
    table = first.table
    assert len(first.computed) == 9 and not first.reused and not first.incomplete
    assert table["run_id"].nunique() == 9
    assert len(table) == 8 * 18 + 1
    assert first.failed_runs == [campaign.ids[-1]]
    assert "outside the 3-DOF model's range" in table.loc[table["status"] == "failed", "message"].iloc[0]
    # rows in campaign order, whatever the completion order; the file on disk is the same table
    assert list(dict.fromkeys(table["run_id"])) == campaign.ids
    assert table.equals(read_results(out))
    assert set(table["worker"]) - {""}  # recorded
    # every worker computed exactly what this process computes
    for k, rid in enumerate(campaign.ids[:3]):
        local = build_table([execute_run(rid, campaign.task(k))])
        assert reproducible_part(local).equals(reproducible_part(table[table["run_id"] == rid].reset_index(drop=True)))
    # statistical sanity against the truth: least squares at 1 % noise finds Cl_p within 2 %
    s = first.summary.set_index(["noise_pct", "parameter"])
    assert abs(s.loc[(1.0, "Cl_p"), "bias"]) < 0.02 * 0.978
    assert s.loc[(1.0, "Cl_p"), "failed_runs"] == 0 and s.loc[(5.0, "Cl_p"), "runs"] == 4
    lost = first.summary[first.summary["speed_kts"] == 700.0]  # every run failed: one line, no parameter
    assert len(lost) == 1 and lost["failed_runs"].iloc[0] == 1 and lost["parameter"].iloc[0] == ""

    # an existing result needs --resume or --force
    with pytest.raises(FlightIDError, match="already holds campaign results"):
        campaign.run(out, scheduler=scheduler, progress=False)
    # resume after losing two runs: only those two are computed, nothing is duplicated
    lost = [campaign.ids[1], campaign.ids[6]]
    kept_mtime = (out / "runs" / f"{campaign.ids[0]}.json").stat().st_mtime_ns
    for rid in lost:
        (out / "runs" / f"{rid}.json").unlink()
    again = campaign.run(out, scheduler=scheduler, resume=True, progress=False)
    assert sorted(again.computed) == sorted(lost) and len(again.reused) == 7
    assert (out / "runs" / f"{campaign.ids[0]}.json").stat().st_mtime_ns == kept_mtime
    assert reproducible_part(again.table).equals(reproducible_part(table))
    nothing = campaign.run(out, scheduler=scheduler, resume=True, progress=False)
    assert nothing.computed == [] and len(nothing.reused) == 9
    assert len(list((out / "runs").glob("*.json"))) == 9
    # --force starts again
    forced = campaign.run(out, scheduler=scheduler, force=True, progress=False)
    assert len(forced.computed) == 9
    with pytest.raises(FlightIDError, match="give one of them"):
        campaign.run(out, scheduler=scheduler, force=True, resume=True, progress=False)


@pytest.mark.usefixtures("no_pixels")
def test_record_campaign_with_globs_and_windows(tmp_path, scheduler):
    rec = simulate(preset("case5"), "lateral", noise_pct=1.0, seed=7)
    rec.write(tmp_path / "flights" / "f1")
    rec.write(tmp_path / "flights" / "f2")
    cfg = write(tmp_path, """
[[runs]]
path = "flights/*.csv"
window = [[0.0, 12.0], [0.0, 20.0]]
group = "sim 160 kn"
[[methods]]
method = "ls"
""")
    result = Campaign.from_toml(cfg).run(tmp_path / "out", scheduler=scheduler, progress=False)
    t = result.table
    assert t["run_id"].nunique() == 4 and (t["status"] == "ok").all()
    assert sorted(set(t["window_end"])) == [12.0, 20.0]
    # truth comes from the sidecar; the full window equals estimating the record directly
    from flightid.estimators import make_estimator

    from flightid.records import FlightRecord

    est = make_estimator("ls").fit(FlightRecord.read(tmp_path / "flights" / "f2.csv"))
    full = t[(t["record"].str.endswith("f2.csv")) & (t["window_end"] == 20.0)].set_index("parameter")
    for p in LATERAL_PARAMETERS:
        assert full.loc[p, "estimate"] == est.value(p)
        assert full.loc[p, "truth"] == rec.meta["truth"][p]
    short = t[t["window_end"] == 12.0]
    assert json.loads(short["diagnostics"].iloc[0])["samples"] == 12 * 25 + 1


@pytest.mark.usefixtures("no_pixels")
@pytest.mark.slow  # starts worker processes / reconstructs two flights
def test_cli_local_cluster_two_workers_same_numbers_as_scheduler(tmp_path, scheduler, capsys):
    cfg = write(tmp_path, SMALL)
    assert main(["campaign", str(cfg), "-o", str(tmp_path / "a"), "--workers", "2"]) == 0
    out = capsys.readouterr().out
    assert "9 runs computed, 0 reused, 1 failed" in out and "honesty ratio" in out
    assert main(["campaign", str(cfg), "-o", str(tmp_path / "b"), "--scheduler", scheduler]) == 0
    a, b = read_results(tmp_path / "a"), read_results(tmp_path / "b")
    assert reproducible_part(a).equals(reproducible_part(b))
    # the report turns the table into figures and a summary
    assert main(["campaign-report", str(tmp_path / "a"), "-o", str(tmp_path / "rep")]) == 0
    names = {p.name for p in (tmp_path / "rep").iterdir()}
    assert {"honesty.png", "accuracy_vs_noise.png", "summary.md", "summary.csv"} <= names
    assert sum(n.startswith("errors_") for n in names) == 2
    md = (tmp_path / "rep" / "summary.md").read_text()
    assert "outside the 3-DOF model's range" in md and "| ls | Cl_p |" in md
    assert main(["campaign-report", str(tmp_path / "a"), "-o", str(tmp_path / "rep")]) == 2  # needs --force


@pytest.mark.usefixtures("no_pixels")
def test_workers_and_scheduler_are_exclusive(tmp_path):
    campaign = Campaign.from_dict({"runs": [{"case": "case5"}], "methods": ["ls"]})
    with pytest.raises(FlightIDError, match="--workers sizes the local cluster"):
        campaign.run(tmp_path / "out", scheduler="tcp://127.0.0.1:1", workers=2, progress=False)
    with pytest.raises(FlightIDError, match="at least 1"):
        campaign.run(tmp_path / "out", workers=0, progress=False)


# ---- one schema: a fleet reduction reconstructs each flight first ----------------------------
FLEET = """
title = "fleet with sensor errors"
[[runs]]
path = "flights/*.csv"
group = "JSBSim 160 kn"
[reconstruction]
enabled = true
[reference]
builtin = "attas-160"
[[methods]]
method = "ls"
"""


@pytest.mark.usefixtures("no_pixels")
@pytest.mark.slow  # starts worker processes / reconstructs two flights
def test_fleet_reduction_reconstructs_each_flight_first(tmp_path, scheduler):
    """Two JSBSim flights with the default sensor errors (biases, flow-vane scale factors, a 0.12 s
    sideslip delay, sensors away from the CG, noise), as contract records: the campaign
    reconstructs each before least squares, gives the numbers `flightid run` gives for the same
    flight, and the reconstruction is what makes them right."""
    from flightid.estimators import make_estimator
    from flightid.records import FlightRecord
    from flightid.runs import read_config, run
    from flightid.sensors import apply_sensors

    for i, seed in enumerate((3, 4)):
        rec = apply_sensors(simulate(preset("case5"), "jsbsim", noise_pct=0.0), "default", seed=seed)
        rec.write(tmp_path / "flights" / f"f{i + 1}")
    result = Campaign.from_toml(write(tmp_path, FLEET)).run(tmp_path / "out", scheduler=scheduler, progress=False)
    t = result.table
    assert t["run_id"].nunique() == 2 and (t["status"] == "ok").all() and (t["reconstruction_time_s"] > 0).all()
    assert set(t["group"]) == {"JSBSim 160 kn"}
    # one reduction, whether a campaign point or a run of the same record with the same table
    one = write(tmp_path, FLEET.replace('[[runs]]\npath = "flights/*.csv"\ngroup = "JSBSim 160 kn"',
                                        f'output = "{(tmp_path / "run").as_posix()}"\n[[records]]\npath = "flights/f1.csv"'),
                "one.toml")
    ls_run = run(read_config(one), progress=False).estimates[0]
    rows = t[t["record"].str.endswith("f1.csv")].set_index("parameter")
    truth = FlightRecord.read(tmp_path / "flights" / "f1.csv").meta["truth"]
    raw = make_estimator("ls").fit(FlightRecord.read(tmp_path / "flights" / "f1.csv"))
    from flightid.aircraft import ATTAS_REFERENCE_DERIVATIVES

    for p in LATERAL_PARAMETERS:
        assert rows.loc[p, "estimate"] == ls_run.value(p) and rows.loc[p, "truth"] == truth[p]
        assert rows.loc[p, "reference"] == ATTAS_REFERENCE_DERIVATIVES[160.0][p]
    for p in ("Cy_r", "Cl_r", "Cn_p", "Cn_r"):  # the rate derivatives the sensor errors spoil most
        corrected, uncorrected = abs(rows.loc[p, "error"]), abs(raw.value(p) - truth[p])
        assert corrected < 0.1 * uncorrected and corrected < 0.07 * abs(truth[p]), p
    assert "[reconstruction]" in rows.loc["Cl_p", "warnings"]  # the reconstruction's notes reach the table


@pytest.mark.usefixtures("no_pixels")
def test_oem_rows_carry_their_fit_statistics():
    campaign = Campaign.from_dict({"runs": [{"case": 5, "noise_pct": 1.0, "seed": 1}], "methods": ["oem", "ls"]})
    table = build_table([execute_run(campaign.ids[0], campaign.task(0))])
    for method in ("ls", "oem"):
        rows = table[table["method"] == method]
        assert len(rows) == 18 and rows["fit_R2"].notna().all() and (rows["fit_R2"] > 0.99).all(), method
        assert rows["fit_residual_std"].notna().all() and rows["fit_time_s"].notna().all()


@pytest.mark.usefixtures("no_pixels")
def test_case_number_and_name_are_one_record(tmp_path):
    a = Campaign.from_dict({"runs": [{"case": 5, "noise_pct": 1.0}], "methods": ["ls"]})
    b = Campaign.from_dict({"runs": [{"case": "case5", "noise_pct": 1.0}], "methods": ["ls"]})
    assert a.ids == b.ids and a.reductions[0].records[0].name == "case5"
    assert a.ids[0].startswith("lateral_case5_160kt_n1_s0-")


@pytest.mark.usefixtures("no_pixels")
def test_elevator_cases_and_axes_in_a_campaign():
    """case = "elv3211" (any spelling) on the JSBSim model, methods on axis = "longitudinal": the
    rows are the longitudinal parameters, the same numbers as estimating by hand, against the
    record's own truth (the JSBSim tables, which noiseless ls recovers)."""
    from flightid.estimators import make_estimator
    from flightid.records import LONGITUDINAL_PARAMETERS

    spec = {"runs": [{"model": "jsbsim", "case": "ELV3211", "noise_pct": 0.0, "duration": 12.0}],
            "methods": [{"method": "ls", "axis": "longitudinal"}]}
    campaign = Campaign.from_dict(spec)
    assert campaign.ids[0].startswith("jsbsim_elv3211_160kt_n0_s0-")
    result = execute_run(campaign.ids[0], campaign.task(0))
    assert result["status"] == "ok"
    rows = {r["parameter"]: r for r in result["estimates"][0]["rows"]}
    assert sorted(rows) == sorted(LONGITUDINAL_PARAMETERS)
    rec = simulate(preset("elv3211"), "jsbsim", noise_pct=0.0, duration=12.0)
    est = make_estimator("ls", axis="longitudinal").fit(rec)
    for p in LONGITUDINAL_PARAMETERS:
        assert rows[p]["estimate"] == est.value(p) and rows[p]["truth"] == rec.meta["truth"][p]
    for p in ("CL_alpha", "CD_alpha2", "Cm_alpha", "Cm_q", "Cm_de"):
        assert rows[p]["estimate"] == pytest.approx(rows[p]["truth"], rel=0.01), p
    with pytest.raises(FlightIDError, match="axis must be one of auto, lateral, longitudinal, both; got 'pitch'"):
        Campaign.from_dict({**spec, "methods": [{"method": "ls", "axis": "pitch"}]})
    with pytest.raises(FlightIDError, match="the 3-DOF lateral model has no elevator: case 'elv3211' needs model"):
        Campaign.from_dict({"runs": [{"model": "lateral", "case": "elv3211"}], "methods": ["ls"]})
    with pytest.raises(FlightIDError, match=r"unknown manoeuvre preset 'elv9' \(known: .*elv3211"):
        Campaign.from_dict({"runs": [{"model": "jsbsim", "case": "elv9"}], "methods": ["ls"]})


@pytest.mark.usefixtures("no_pixels")
def test_seed_placeholder():
    new = {"runs": [{"case": 5, "seed": [3, 4]}], "methods": [{"method": "delta-paper", "seed": "$seed"}]}
    c_new = Campaign.from_dict(new)
    assert len(c_new.ids) == 2
    assert [c_new.task(k)["reduction"]["records"][0]["seed"] for k in (0, 1)] == [3, 4]
    assert [c_new.methods[0].options_for(r.seed)["seed"] for r in c_new.reductions] == [3, 4]


@pytest.mark.usefixtures("no_pixels")
def test_results_message_names_the_file_written(tmp_path, scheduler, capsys, monkeypatch):
    """Without pyarrow the table is written as results.csv, and the message says so."""
    import flightid.campaign.runner as R

    def no_pyarrow(table):
        raise ImportError("no pyarrow")

    monkeypatch.setattr(R, "table_bytes", no_pyarrow)
    cfg = write(tmp_path, "[[runs]]\ncase = 5\nduration = 6.0\n[[methods]]\nmethod = 'ls'\n")
    assert main(["campaign", str(cfg), "-o", str(tmp_path / "out"), "--scheduler", scheduler]) == 0
    out = capsys.readouterr().out
    assert f"wrote {tmp_path / 'out' / 'results.csv'} (18 rows)" in out and "parquet" not in out
    assert (tmp_path / "out" / "results.csv").exists() and not (tmp_path / "out" / "results.parquet").exists()
    assert len(read_results(tmp_path / "out")) == 18


REPO = Path(__file__).resolve().parents[1]


@pytest.mark.usefixtures("no_pixels")
def test_shipped_campaigns_parse_to_what_they_say(tmp_path):
    small = Campaign.from_toml(REPO / "tools" / "campaign_small.toml")
    assert len(small.ids) == 2 * 2 * 10 + 1
    assert [(m.label, m.method, m.options) for m in small.methods] == [
        ("ls", "ls", {}), ("delta-paper", "delta-paper", {"seed": "$seed"})]
    first, last = small.reductions[0].records[0], small.reductions[-1].records[0]
    assert (first.source["case"], first.source["noise_pct"], first.seed) == ("case5", 1.0, 0)
    assert (last.source["case"], last.source["speed_kts"]) == ("case5", 700.0)
    long = Campaign.from_toml(REPO / "tools" / "campaign_longitudinal.toml")
    assert len(long.ids) == 2 * 10
    assert [(m.label, m.method, m.options.get("axis")) for m in long.methods] == [
        ("ls", "ls", "longitudinal"), ("oem", "oem", "longitudinal"), ("delta-refined", "delta-refined", "longitudinal")]
    recs = [r.records[0] for r in long.reductions]
    assert {(r.source["model"], r.source["case"], r.source["noise_pct"]) for r in recs} == {("jsbsim", "elv3211", 2.0)}
    assert sorted({r.source["speed_kts"] for r in recs}) == [160.0, 220.0] and sorted({r.seed for r in recs}) == list(range(10))
    bias = Campaign.from_toml(REPO / "tools" / "campaign_bias_scatter.toml")
    assert len(bias.ids) == 2 * 8 and [m.label for m in bias.methods] == ["ls", "fdee"]
    assert {r.records[0].source["model"] for r in bias.reductions} == {"jsbsim"}
    paper = Campaign.from_toml(REPO / "tools" / "campaign_paper.toml")
    assert len(paper.ids) == 300 and [m.label for m in paper.methods] == ["ls", "oem", "delta-paper", "delta-refined"]
    assert {r.records[0].source["noise_pct"] for r in paper.reductions} == {0.0, 1.0, 5.0}
    # the fleet example reads ../flights/attas_ailrud1.csv beside tools/: a copy with a record there
    (tmp_path / "tools").mkdir()
    (tmp_path / "tools" / "fleet.toml").write_text((REPO / "tools" / "campaign_fleet.toml").read_text())
    simulate(preset("case5"), "lateral", duration=60.0).write(tmp_path / "flights" / "attas_ailrud1")
    fleet = Campaign.from_toml(tmp_path / "tools" / "fleet.toml")
    assert len(fleet.ids) == 2 + 5
    recs = [r.records[0] for r in fleet.reductions]
    assert {Path(r.source["path"]) for r in recs} == {(tmp_path / "flights" / "attas_ailrud1.csv").resolve()}
    assert [r.windows for r in recs[:3]] == [[(0.0, 30.0)], [(30.0, 60.0)], [(0.0, 60.0)]]
    assert [r.group for r in fleet.reductions] == ["ATTAS 16000 ft"] * 2 + ["ATTAS seeds"] * 5
    assert [r.seed for r in recs[2:]] == [0, 1, 2, 3, 4] and recs[0].source["format"] == "record"
