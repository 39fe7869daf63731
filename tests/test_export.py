"""flightid export: estimates written back as a JSBSim aircraft.

Truths checked against: stock JSBSim in a separate process (it loads and trims the exported
aircraft); the JSBSim ATTAS record itself (its own true derivatives, exported and flown on the
record's surfaces, give back every channel); the ATTAS tables (truth_derivatives) for what
the base model supplies and for the interpolation between two exported conditions.
"""

from __future__ import annotations

import json
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

import flightid
from flightid.cli import main
from flightid.errors import FlightIDError
from flightid.estimators import make_estimator
from flightid.importers import import_file
from flightid.manoeuvres import preset, replay
from flightid.records import LATERAL_PARAMETERS, LONGITUDINAL_PARAMETERS, Estimate
from flightid.simulation.jsbsim import simulate_jsbsim, truth_derivatives
from flightid.simulation.jsbsim_fdm import new_fdm, trim_level_flight

ATTAS_DIR = Path(__file__).resolve().parents[1].parent / "shared" / "reference" / "attas"
#: Channels compared in the round trip (the surfaces are the record's by construction).
CHANNELS = ("V", "alpha", "beta", "p", "q", "r", "phi", "theta", "psi", "ax", "ay", "az", "h")


def truth_estimate(record, names=LATERAL_PARAMETERS + LONGITUDINAL_PARAMETERS, speed_kts=160.0, method="truth"):
    t = truth_derivatives(speed_kts)
    return Estimate(method, {k: {"value": t[k], "std": 0.001} for k in names}, record.name,
                    record_path=None if record.path is None else str(record.path))


@pytest.fixture(scope="module")
def records():
    """JSBSim ATTAS at 160 kn: the paper's case 5 (aileron, rudder) and an elevator 3-2-1-1,
    sampled at the integration rate (125 Hz) so that the replayed surfaces are the flown ones."""
    kw = dict(rate_hz=125.0, integration_hz=125.0)
    return {"lateral": simulate_jsbsim(preset("case5"), 160.0, **kw),
            "longitudinal": simulate_jsbsim(preset("elv3211"), 160.0, duration=15.0, **kw)}


def _worst(record, flown) -> tuple[float, str]:
    return max((float(np.max(np.abs(record[c] - flown[c])) / np.ptp(record[c])), c) for c in CHANNELS)


def test_round_trip_of_the_true_derivatives_within_one_percent(records, tmp_path):
    """A lateral and a longitudinal estimate at one condition combine into one model; flown on
    each record's surfaces it reproduces the JSBSim ATTAS record within 1 % of every channel's
    excursion (the export loses nothing; measured: about 0.05 %)."""
    lat, lon = records["lateral"], records["longitudinal"]
    ests = [truth_estimate(lat, LATERAL_PARAMETERS), truth_estimate(lon, LONGITUDINAL_PARAMETERS)]
    model = flightid.export(ests, tmp_path / "m", records=[lat, lon])
    assert model.database.schedule is None and len(model.database.points) == 1
    for rec in (lat, lon):
        flown = simulate_jsbsim(replay(rec), 160.0, rate_hz=125.0, integration_hz=125.0, model=model.root)
        worst, channel = _worst(rec, flown)
        assert worst < 0.01, (rec.name, channel, worst)
        assert flown.meta["truth_at_trim"] == pytest.approx(truth_derivatives(160.0), abs=1e-9)


#: Stock JSBSim, by itself: load the model from its root, trim level at an EAS and altitude.
STOCK_TRIM = (
    "import sys, jsbsim\n"
    "fdm = jsbsim.FGFDMExec(sys.argv[1]); fdm.set_debug_level(0)\n"
    "assert fdm.load_model(sys.argv[2])\n"
    "for k in ('ic/h-sl-ft', 'ic/ve-kts'): fdm[k] = float(sys.argv[3 if k == 'ic/h-sl-ft' else 4])\n"
    "fdm['ic/gamma-deg'] = 0.0; fdm['propulsion/set-running'] = -1\n"
    "fdm.run_ic(); fdm['simulation/do_simple_trim'] = 1\n"
    "print(fdm['aero/alpha-rad'], fdm['velocities/ve-kts'], fdm['accelerations/qdot-rad_sec2'])\n")


def stock_trim(model, altitude_ft: float, eas_kts: float) -> tuple[float, float, float]:
    """(alpha, EAS, qdot) of the model trimmed by stock JSBSim in a separate process."""
    done = subprocess.run([sys.executable, "-c", STOCK_TRIM, str(model.root), model.name, str(altitude_ft),
                           str(eas_kts)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-500:]
    return tuple(float(x) for x in done.stdout.split()[-3:])


def test_stock_jsbsim_loads_and_trims_it_in_another_process(records, tmp_path):
    rec = records["lateral"]
    model = flightid.export([truth_estimate(rec)], tmp_path / "m", records=[rec], name="ATTAS_rt")
    alpha, ve, qdot = stock_trim(model, 16000.0, 160.0)
    assert alpha == pytest.approx(rec.meta["condition"]["alpha"], abs=2e-4)
    assert ve == pytest.approx(160.0, abs=0.01) and abs(qdot) < 1e-3


@pytest.mark.slow
@pytest.mark.skipif(not ATTAS_DIR.exists(), reason=f"ATTAS reference data not found at {ATTAS_DIR}")
def test_real_attas_lateral_and_longitudinal_estimates_make_one_model(tmp_path):
    """ls on fAttasAilRud1's first manoeuvre (192 kn) and on fAttasElv1 (198 kn): one test
    point at their mean condition, every derivative from the two estimates, and stock JSBSim
    trims the model there at the elevator record's angle of attack (within 0.5 deg)."""
    lateral = import_file(ATTAS_DIR / "fAttasAilRud1.mat")[0]
    elevator = import_file(ATTAS_DIR / "fAttasElv1.mat")[0]
    ests = [make_estimator("ls").fit(r) for r in (lateral, elevator)]
    model = flightid.export(ests, tmp_path / "m", records=[lateral, elevator])
    (cond,) = model.metadata["conditions"]
    assert cond["from_base"] == {} and 194.0 < cond["condition"]["eas_kts"] < 197.0
    alpha, ve, _ = stock_trim(model, cond["condition"]["altitude_ft"], cond["condition"]["eas_kts"])
    assert alpha == pytest.approx(float(np.mean(elevator["alpha"][:25])), abs=np.radians(0.5))


def test_missing_derivatives_refused_without_a_base_and_taken_from_it(records, tmp_path):
    rec = records["lateral"]
    est = truth_estimate(rec, LATERAL_PARAMETERS)
    est.parameters["Cl_da"]["identifiable"] = False
    with pytest.raises(FlightIDError, match=r"no value for .*Cl_da \(marked not identifiable.*CL_0 \(not estimated\)"):
        flightid.export([est], tmp_path / "a", records=[rec])
    assert not (tmp_path / "a" / "flightid_model.json").exists()
    model = flightid.export([est], tmp_path / "b", records=[rec], base="ATTAS")
    meta = json.loads((model.root / "flightid_model.json").read_text())
    (cond,) = meta["conditions"]
    assert set(cond["from_base"]) == {"Cl_da", *LONGITUDINAL_PARAMETERS}
    assert cond["derivatives"]["Cm_q"]["value"] == truth_derivatives(160.0)["Cm_q"]
    assert cond["derivatives"]["Cl_p"] == {"value": truth_derivatives(160.0)["Cl_p"], "std": 0.001,
                                           "source": "estimate", "method": "truth", "record": rec.name,
                                           "file": "truth estimate #1"}
    assert cond["condition"]["eas_kts"] == 160.0 and cond["condition"]["mach"] == pytest.approx(0.3297, abs=1e-3)
    text = model.xml.read_text()
    assert f"flightid {flightid.__version__}" in text and "truth on case5" in text and "std 0.001" in text
    assert "marked not identifiable by truth" in text


def test_two_speeds_become_tables_jsbsim_interpolates(tmp_path):
    """Estimates at 140 and 200 kn: tables against velocities/ve-kts with those breakpoints;
    JSBSim trimmed at 180 kn flies the linear interpolation (the ATTAS's own tables are linear
    from 160 to 250 kn, so above 160 kn the interpolation is the truth)."""
    recs = [simulate_jsbsim(preset("case1"), kts, duration=1.0) for kts in (160.0, 200.0)]
    ests = [truth_estimate(r, speed_kts=kts) for r, kts in zip(recs, (160.0, 200.0))]
    model = flightid.export(ests, tmp_path / "m", records=recs)
    meta = json.loads((model.root / "flightid_model.json").read_text())
    assert meta["schedule"]["property"] == "velocities/ve-kts" and meta["schedule"]["breakpoints"] == [160.0, 200.0]
    fn = next(f for f in ET.parse(model.xml).getroot().iter("function") if f.get("name") == "aero/derivatives/Cy_r")
    assert fn.find("table/independentVar").text == "velocities/ve-kts"
    fdm = new_fdm(1.0 / 125.0, [], model.xml.parent)
    trim_level_flight(fdm, 180.0, 16000.0)
    truth = truth_derivatives(180.0)
    for k in LATERAL_PARAMETERS + LONGITUDINAL_PARAMETERS:
        assert fdm[f"aero/derivatives/{k}"] == pytest.approx(truth[k], abs=1e-9), k


def test_same_speed_other_altitude_schedules_on_mach(tmp_path):
    recs = [simulate_jsbsim(preset("case1"), 160.0, altitude_ft=alt, duration=1.0) for alt in (8000.0, 20000.0)]
    model = flightid.export([truth_estimate(r) for r in recs], tmp_path / "m", records=recs)
    assert model.metadata["schedule"]["property"] == "velocities/mach"
    machs = model.metadata["schedule"]["breakpoints"]
    assert machs == sorted(machs) and machs[0] == pytest.approx(recs[0].meta["condition"]["mach"])


def test_refusals(records, tmp_path):
    lat, lon = records["lateral"], records["longitudinal"]
    with pytest.raises(FlightIDError, match="both determine Cy_0 at 160.0 kn EAS"):
        flightid.export([truth_estimate(lat), truth_estimate(lat, method="ls")], tmp_path / "a", records=[lat])
    heavy = lon.copy()
    heavy.meta["aircraft"]["mass"] *= 1.1
    with pytest.raises(FlightIDError, match="different aircraft constants \\(mass"):
        flightid.export([truth_estimate(lat, LATERAL_PARAMETERS), truth_estimate(heavy, LONGITUDINAL_PARAMETERS)],
                        tmp_path / "b", records=[lat, heavy])
    odd = truth_estimate(lat, LATERAL_PARAMETERS)
    odd.parameters["Cl_a1"] = {"value": 0.1, "std": 0.01}
    with pytest.raises(FlightIDError, match=r"no term for Cl_a1"):
        flightid.export([odd], tmp_path / "d", records=[lat], base="ATTAS")
    with pytest.raises(FlightIDError, match="unknown base model 'F28'"):
        flightid.export([truth_estimate(lat, LATERAL_PARAMETERS)], tmp_path / "c", records=[lat], base="F28")


def test_cli_writes_the_layout_and_its_error_paths(records, tmp_path, capsys):
    rec = records["lateral"]
    stem = tmp_path / "case5"
    rec.write(stem)
    est = tmp_path / "ls.json"
    truth_estimate(flightid.FlightRecord.read(f"{stem}.csv"), LATERAL_PARAMETERS, method="ls").write(est)
    out = tmp_path / "model"
    assert main(["export", str(est), "-o", str(out), "--base", "ATTAS"]) == 0
    assert (out / "aircraft" / "ATTAS_ls" / "ATTAS_ls.xml").is_file()
    assert sorted(p.name for p in (out / "aircraft" / "ATTAS_ls" / "Engines").iterdir()) == ["M45H.xml", "direct.xml"]
    capsys.readouterr()
    cases = [
        (["export", str(est), "-o", str(out), "--base", "ATTAS"], "exists; use --force"),
        (["export", str(est), "-o", str(tmp_path / "m2")], "no value for CL_0 (not estimated), CL_alpha"),
        (["export", str(est), "-o", str(tmp_path / "m3"), "--base", "ATTAS", "--name", "a b"], "model name 'a b'"),
        (["export", str(tmp_path / "none.json"), "-o", str(tmp_path / "m4")], "estimate file not found"),
        (["export", str(est), "-o", str(est)], "an input of this command"),
        (["export", str(est), "-o", str(tmp_path / "m5"), "--format", "fmu"], "invalid choice: 'fmu'"),
        (["export", str(est), "-o", str(out), "--base", "ATTAS", "--name", "other", "--force"],
         "already holds the aircraft ATTAS_ls"),
    ]
    for argv, message in cases:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert message in err and err.count("\n") == 1, err
    stem.with_suffix(".csv").rename(tmp_path / "moved.csv")
    assert main(["export", str(est), "-o", str(tmp_path / "m6"), "--base", "ATTAS"]) == 2
    assert "its record 'case5' is not found" in capsys.readouterr().err
    (tmp_path / "moved.csv").rename(stem.with_suffix(".csv"))
    assert main(["export", str(est), "-o", str(out), "--base", "ATTAS", "--force", "--record", f"{stem}.csv"]) == 0


def test_export_takes_under_a_second(records, tmp_path):
    lat, lon = records["lateral"], records["longitudinal"]
    ests = [truth_estimate(lat, LATERAL_PARAMETERS), truth_estimate(lon, LONGITUDINAL_PARAMETERS)]
    flightid.export(ests, tmp_path / "warm", records=[lat, lon])
    model = flightid.export(ests, tmp_path / "m", records=[lat, lon])
    assert model.timing_s < 1.0


def test_records_of_one_test_point_combine_at_their_mean_condition(tmp_path):
    """A lateral record at 160 kn and a longitudinal one at 166 kn (a real test point's spread,
    fAttasAilRud1 and fAttasElv1: 192 and 198 kn) are one condition, at 163 kn."""
    lat = simulate_jsbsim(preset("case1"), 160.0, duration=1.0)
    lon = simulate_jsbsim(preset("elv3211"), 166.0, duration=1.0)
    ests = [truth_estimate(lat, LATERAL_PARAMETERS), truth_estimate(lon, LONGITUDINAL_PARAMETERS, speed_kts=166.0)]
    model = flightid.export(ests, tmp_path / "m", records=[lat, lon])
    assert model.metadata["schedule"] is None
    (cond,) = model.metadata["conditions"]
    assert cond["condition"]["eas_kts"] == pytest.approx(163.0) and cond["from_base"] == {}


def test_an_exported_model_is_a_base(records, tmp_path):
    """A model flightid wrote serves as the base of another export: its tables at the
    condition fill what the new estimate does not give."""
    lat, lon = records["lateral"], records["longitudinal"]
    first = flightid.export([truth_estimate(lon)], tmp_path / "first", records=[lon])
    est = truth_estimate(lat, LATERAL_PARAMETERS, method="ls")
    model = flightid.export([est], tmp_path / "second", records=[lat], base=str(first.root))
    (cond,) = model.metadata["conditions"]
    assert set(cond["from_base"]) == set(LONGITUDINAL_PARAMETERS)
    assert cond["derivatives"]["Cm_q"]["value"] == truth_derivatives(160.0)["Cm_q"]
