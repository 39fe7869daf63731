"""Proof of match (flightid.proof, flightid.report.proof, flightid proof-of-match): the true
JSBSim ATTAS passes every Part 60 test its own records support, a model with Cn_r halved
fails the Dutch-roll damping, records without the needed input or free response are "not
supported", the tolerance arithmetic against hand-computed values, the CLI's error paths."""

from __future__ import annotations

import math
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from flightid.cli import main
from flightid.errors import FlightIDError
from flightid.manoeuvres import preset
from flightid.proof import match
from flightid.proof.free_response import fit_oscillation
from flightid.proof.part60 import Criterion, Tolerance, supported_tests
from flightid.proof.part60 import TestResult as Part60Result
from flightid.simulation import simulate
from flightid.simulation.jsbsim_playback import playback
from flightid.units import DEG

ROOT = Path(__file__).resolve().parents[1]
ATTAS = ROOT / "aircraft" / "ATTAS"


@pytest.fixture(scope="module")
def combined60():
    """Elevator, aileron and rudder 3-2-1-1s and 32 s of free flight: every test supported."""
    return simulate(preset("combined"), "jsbsim", speed_kts=160, duration=60.0, noise_pct=0)


@pytest.fixture(scope="module")
def case5():
    return simulate(preset("case5"), "jsbsim", speed_kts=160, noise_pct=0)


def _by_test(result, label):
    return {r.test: r for r in result.tests[label]}


def test_true_model_passes_every_test_its_own_record_supports(combined60):
    res = match(ROOT, [combined60])
    tests = _by_test(res, combined60.name)
    assert all(r.supported for r in tests.values()), [r.explanation() for r in tests.values()]
    assert res.passed
    # the export path loses nothing: the playback of the true model reproduces its own record
    assert min(r.margin for r in tests.values()) > 0.9
    assert max(res.theil[combined60.name].values()) < 0.02
    dr = res.modes[combined60.name]["Dutch roll"]
    assert dr["record"].period == pytest.approx(dr["model"].period, rel=1e-3)
    assert 3.5 < dr["record"].period < 4.5 and 0.1 < dr["record"].damping_ratio < 0.3


def _halved_cn_r(tmp_path: Path) -> Path:
    folder = tmp_path / "ATTAS_half_cnr" / "aircraft" / "ATTAS"
    shutil.copytree(ATTAS, folder)
    xml = folder / "ATTAS.xml"
    text = xml.read_text()
    head, rest = text.split('<function name="aero/derivatives/Cn_r">', 1)
    body, tail = rest.split("</function>", 1)
    body = re.sub(r"(\d+)\s+(-?\d+\.\d+)", lambda m: f"{m.group(1)}        {float(m.group(2)) / 2:.4f}", body)
    xml.write_text(head + '<function name="aero/derivatives/Cn_r">' + body + "</function>" + tail)
    return tmp_path / "ATTAS_half_cnr"


def test_halved_cn_r_fails_the_dutch_roll_damping(tmp_path, case5):
    res = match(_halved_cn_r(tmp_path), [case5])
    dr = _by_test(res, case5.name)["dutch_roll"]
    assert dr.supported and dr.passed is False
    crit = {c.quantity: c for g in dr.groups for c in g}
    assert not crit["damping_ratio"].passed and not crit["time_to_half"].passed
    assert crit["damping_ratio"].model < crit["damping_ratio"].record  # less yaw damping
    assert "Cn_r" in dr.explanation() and "damping_ratio" in dr.explanation()
    assert not res.passed


def test_not_supported_without_input_or_free_oscillation(case5):
    support = supported_tests(case5)
    assert support["short_period"] == "no elevator input"
    assert "free flight after the lateral inputs" in support["spiral"]
    elv = simulate(preset("elv3211"), "jsbsim", speed_kts=160, noise_pct=0)
    res = match(ROOT, [elv])
    tests = _by_test(res, elv.name)
    assert tests["phugoid"].supported is False and tests["phugoid"].passed is None
    assert "no free oscillation" in tests["phugoid"].explanation()
    assert tests["short_period"].passed
    # an input running to the record's end leaves no free response
    cut = case5.window(None, 11.0)
    assert supported_tests(cut)["dutch_roll"] == "the input runs to the record's end: no free response"


def test_tolerance_arithmetic_against_hand_values():
    roll = Tolerance("p", 2.0 * DEG, 0.10)
    assert roll.of(30 * DEG) == pytest.approx(3 * DEG)      # 10 % of 30 deg/s beats 2 deg/s
    assert roll.of(10 * DEG) == pytest.approx(2 * DEG)      # 2 deg/s beats 10 % of 10 deg/s
    assert Tolerance("period", 0.5, 0.10).of(4.0) == pytest.approx(0.5)
    assert Tolerance("period", 0.5, 0.10).of(8.0) == pytest.approx(0.8)
    c = Criterion("damping_ratio", 0.10, 0.115, 0.015, 0.02, "±0.02")
    assert c.passed and c.margin == pytest.approx(0.25)
    bad = Criterion("time_to_half", 2.0, 2.5, 0.5, 0.2, "±10 %")
    assert not bad.passed and bad.margin == pytest.approx(-1.5)
    # an "or" takes the better alternative, the test its worst group
    r = Part60Result("dutch_roll", True, groups=[[Criterion("period", 4, 4.1, 0.1, 0.5, "")], [bad, c]])
    assert r.passed and r.margin == pytest.approx(0.25)
    r = Part60Result("dutch_roll", True, groups=[[Criterion("period", 4, 5, 1.0, 0.5, "")], [c]])
    assert r.passed is False and r.margin == pytest.approx(-1.0)
    assert Part60Result("spiral", False, "too short").passed is None


def test_damped_sinusoid_fit_against_its_own_parameters():
    t = np.arange(0, 12, 0.04)
    wn, zeta = 1.6, 0.18
    sigma, wd = zeta * wn, wn * math.sqrt(1 - zeta**2)
    y = 0.02 * np.exp(-sigma * t) * np.cos(wd * t + 0.3) + 0.001
    o = fit_oscillation(t, y)
    assert o.supported
    assert o.period == pytest.approx(2 * math.pi / wd, rel=1e-4)
    assert o.damping_ratio == pytest.approx(zeta, rel=1e-3)
    assert o.time_to_half == pytest.approx(math.log(2) / sigma, rel=1e-3)
    growing = fit_oscillation(t, 0.02 * np.exp(0.05 * t) * np.cos(wd * t))
    assert growing.time_to_half == pytest.approx(-math.log(2) / 0.05, rel=1e-3)   # time to double
    assert not fit_oscillation(t[:50], np.exp(-t[:50])).supported                  # no oscillation


def test_segments_retrim_at_each_start(case5):
    pb = playback(ATTAS, case5, segments=5.0)
    assert pb.segments == [0.0, 5.0, 10.0, 15.0]
    assert "4 segment(s) of 5 s" in pb.mode
    assert len(pb.record) == len(case5)
    # segments starting mid-manoeuvre (5 s, 10 s: in the aileron and the rudder 3-2-1-1) start
    # from the record's state with the surfaces where the record has them: no jump at the seams
    for ch in ("p", "r", "beta", "phi"):
        assert np.max(np.abs(pb.record[ch] - case5[ch])) < 0.02 * np.ptp(case5[ch]), ch


@pytest.mark.usefixtures("no_pixels")
def test_cli_writes_the_report_and_refuses_bad_input(tmp_path, case5, capsys):
    stem = tmp_path / "c5"
    case5.write(stem)
    out = tmp_path / "proof"
    assert main(["proof-of-match", str(ROOT), f"{stem}.csv", "-o", str(out)]) == 0
    assert {"proof.md", "proof.html", "proof.csv"} <= {p.name for p in out.iterdir()}
    assert "Dutch roll" in (out / "proof.md").read_text()
    capsys.readouterr()
    cases = [
        (["proof-of-match", str(ROOT), f"{stem}.csv", "-o", str(out)], "exists; use --force"),
        (["proof-of-match", str(tmp_path / "nowhere"), f"{stem}.csv", "-o", str(tmp_path / "o2")], "not found"),
        (["proof-of-match", str(tmp_path), f"{stem}.csv", "-o", str(tmp_path / "o3")], "is not a JSBSim model"),
        (["proof-of-match", str(ROOT), f"{stem}.csv", "-o", str(tmp_path / "o4"), "--segments", "-1"],
         "positive number of seconds"),
    ]
    for argv, said in cases:
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert said in err and len(err.strip().splitlines()) == 1, err


def test_record_without_controls_or_trim_is_a_one_line_error(tmp_path, case5, capsys):
    bare = case5.copy()
    bare.data = bare.data.drop(columns=["da", "dr", "de"])
    with pytest.raises(FlightIDError, match="no control inputs"):
        playback(ATTAS, bare)
    slow = case5.with_channels(V=case5["V"] * 0.3)   # 50 kn: the ATTAS cannot fly level
    stem = tmp_path / "slow"
    slow.write(stem)
    assert main(["proof-of-match", str(ATTAS), f"{stem}.csv", "-o", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "trim failed" in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "o" / "proof.md").exists()


def _run_data(tmp_path, **proof):
    return {"output": str(tmp_path / "out"),
            "records": [{"model": "jsbsim", "case": 5, "noise_pct": 0, "name": "case5"},
                        {"model": "jsbsim", "case": 1, "noise_pct": 0, "name": "case1"}],
            "methods": [{"method": "ls"}], "proof_of_match": proof}


@pytest.mark.parametrize("proof, message", [
    ({"records": ["case9"]}, "no record named 'case9'"),
    ({"records": ["case1", "case5"]}, "every record to estimate from is held back"),
    ({"records": "case1"}, "must be a list of record names"),
    ({"records": ["case1"], "segments": 0}, "segments must be a positive number of seconds"),
    ({"records": ["case1"], "base": 3}, "base must be a model name"),
    ({"records": ["case1"], "seed": 1}, "unknown key 'seed'"),
])
def test_proof_of_match_config_errors(tmp_path, proof, message):
    from flightid.runs.config import Config

    with pytest.raises(FlightIDError, match=message) as exc:
        Config.from_dict(_run_data(tmp_path, **proof), base_dir=tmp_path)
    assert "\n" not in str(exc.value)


def test_a_campaign_refuses_proof_of_match(tmp_path):
    from flightid.campaign import Campaign

    with pytest.raises(FlightIDError, match=r"\[proof_of_match\] is for flightid run") as exc:
        Campaign.from_dict(_run_data(tmp_path, records=["case1"]), base_dir=tmp_path)
    assert "\n" not in str(exc.value)


@pytest.mark.slow
def test_run_exports_each_estimate_and_flies_it_on_the_held_back_record(tmp_path, capsys):
    from flightid.runs import run_config

    cfg = tmp_path / "run.toml"
    cfg.write_text(f'output = "{tmp_path / "out"}"\n'
                   '[[records]]\nname = "case5"\nmodel = "jsbsim"\ncase = 5\nnoise_pct = 0\n'
                   '[[records]]\nname = "combined"\nmodel = "jsbsim"\ncase = "combined"\nduration = 40\nnoise_pct = 0\n'
                   '[[methods]]\nmethod = "ls"\n[proof_of_match]\nrecords = ["combined"]\n')
    res = run_config(cfg, progress=False)
    assert [e.record for e in res.estimates] == ["case5"]        # the held-back record is not estimated from
    out = tmp_path / "out"
    assert (out / "models" / "ls" / "flightid_model.json").exists() and (out / "proof" / "ls" / "proof.html").exists()
    table = res.proof_of_match.set_index("test")
    # case5 excites no elevator: its longitudinal derivatives come from the base ATTAS, so every
    # lateral test the 40 s record supports passes, estimated from a different manoeuvre
    assert bool(table.loc["dutch_roll", "passed"]) and bool(table.loc["roll_response", "passed"])
    assert "proof of match" in capsys.readouterr().out


ATTAS_RECORDS = ROOT.parent / "shared" / "reference" / "attas"


@pytest.mark.slow
@pytest.mark.skipif(not ATTAS_RECORDS.exists(), reason=f"ATTAS reference data not found at {ATTAS_RECORDS}")
def test_real_attas_round_trip_aileron_part_model_on_the_rudder_part(tmp_path):
    """fAttasAilRud1's aileron part (with fAttasElv1) estimated by oem, exported, flown on its
    rudder part: the Dutch roll matches (measured margin +0.65); the simulator's ATTAS damps the
    flight's Dutch roll too much (record 0.091, model 0.163) and fails it on the damping."""
    from flightid import export, proof_of_match
    from flightid.estimators import make_estimator
    from flightid.importers import import_file
    from flightid.reconstruction import FlightPathReconstruction

    mat = ATTAS_RECORDS / "fAttasAilRud1.mat"
    recs = [import_file(ATTAS_RECORDS / "fAttasElv1.mat")[0], import_file(mat, start=50.08, end=80.04)[0],
            import_file(mat, start=110.16, end=140.16)[0]]
    for r, name in zip(recs, ("elv1", "ailrud1_1", "ailrud1_2")):
        r.name = name
    elv1, ail1, rud1 = FlightPathReconstruction(estimate_delays=True, min_delay=-0.2).fit(recs).records
    est = make_estimator("oem").fit([ail1, elv1])
    model = export(est, tmp_path / "m", base="ATTAS", records=[ail1, elv1])
    dr = _by_test(proof_of_match(model.root, [rud1]), "ailrud1_2")["dutch_roll"]
    assert dr.supported and dr.passed and dr.margin > 0.3
    sim = _by_test(proof_of_match(ATTAS, [rud1]), "ailrud1_2")["dutch_roll"]
    assert sim.passed is False and "damping_ratio" in sim.explanation()
