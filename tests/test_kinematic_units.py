"""Units of the angle and rate channels by kinematic consistency (flightid.records.kinematic_units):
every generator's record passes, a channel in degrees (or 57 times too small, or of the wrong
sign) is named, whatever its magnitude, at validation, at import and on the command line."""

from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import ACCEL_POSITION, MOMENT_REFERENCE, independent_inputs
from flightid.errors import FlightIDError
from flightid.records import FlightRecord
from flightid.records.kinematic_units import ANGULAR, MIN_MARGIN, diagnose
from flightid.noise import add_noise
from flightid.simulation.independent import lateral as independent_sim
from flightid.simulation.independent import longitudinal as independent_longitudinal
from flightid.records import PLAUSIBLE_RADIANS
from flightid.units import DEG

UNIT = {"rad": "deg", "rad/s": "deg/s", "rad/s^2": "deg/s^2"}


@pytest.fixture(scope="module")
def gentle_elevator():
    """The independent longitudinal jet, a small elevator 3-2-1-1 (q peaks at 3.4 deg/s, below
    the rate's magnitude limit even in deg/s), 2 % noise."""
    return add_noise(independent_longitudinal.independent_longitudinal_record(
        inputs=independent_longitudinal.elevator_3211(amplitude=-0.012), name="gentle"), 2.0, seed=1)


@pytest.fixture(scope="module")
def fast_records(gentle_elevator):
    """Records of the fast generators: flightid's 3-DOF (noiseless and 5 % noise), the
    independent lateral simulator (full Euler kinematics, pitch oscillation, sensor offsets)
    and the independent longitudinal jet."""
    from flightid.manoeuvres import preset
    from flightid.simulation.lateral import simulate_lateral

    lateral = independent_sim.independent_record(
        independent_sim.default_aircraft(), independent_sim.default_derivatives(), independent_inputs,
        duration=15.0, dt=0.04, accel_position=ACCEL_POSITION, moment_reference=MOMENT_REFERENCE,
        pitch_rate_amplitude=0.01, name="testjet")
    return {"case5": simulate_lateral(preset("case5")),
            "case2 5 %": simulate_lateral(preset("case2"), noise_pct=5.0, seed=2),
            "independent lateral": lateral, "gentle elevator": gentle_elevator}


def _moving(rec, ch):
    return float(np.ptp(rec[ch])) > 1e-6


def test_the_issue_q_in_deg_per_s_below_four_is_refused(gentle_elevator):
    """q in deg/s whose peak stays below 4 (the rate's magnitude limit in rad/s): refused, naming
    q and deg/s, where the estimator used to return Cm_q -0.50 for -19."""
    data = gentle_elevator.data.copy()
    data["q"] = np.degrees(data["q"])
    assert np.max(np.abs(data["q"])) < PLAUSIBLE_RADIANS["q"]
    with pytest.raises(FlightIDError) as e:
        FlightRecord(data, gentle_elevator.meta, "gentle").check("ls longitudinal")
    assert str(e.value).startswith("gentle: channel 'q' is in deg/s, not rad/s: the Euler kinematics of theta")


def test_good_records_pass_with_room(fast_records):
    """No generator's record is refused, and no wrong hypothesis comes within half the margin
    that refuses a record in a relation it explains."""
    for name, rec in fast_records.items():
        rec.check()
        assert diagnose(rec.data).largest_alternative_margin() < MIN_MARGIN / 2, name


@pytest.mark.parametrize("factor, words", [(1 / DEG, "is in {unit}, not {rad}"),
                                           (DEG, "is 57 times too small for {rad}"),
                                           (-1.0, "has the wrong sign for the contract's axes")])
def test_each_channel_in_another_unit_is_named(fast_records, factor, words):
    """Every angle and rate channel that moves, in degrees, 57 times too small or of the wrong
    sign, is named with its likely unit (or refused by magnitude first, where degrees exceed the
    radian limit)."""
    for name, rec in fast_records.items():
        for ch in (c for c in ANGULAR if c in rec.data and _moving(rec, c)):
            data = rec.data.copy()
            data[ch] = data[ch] * factor
            with pytest.raises(FlightIDError) as e:
                FlightRecord(data, rec.meta, "x").check()
            msg = str(e.value)
            if factor == 1 / DEG and np.max(np.abs(data[ch])) > PLAUSIBLE_RADIANS.get(ch, np.inf):
                assert f"'{ch}' reaches" in msg and "degrees where radians" in msg, (name, ch, msg)
            else:
                said = words.format(unit=UNIT[ANGULAR[ch]], rad=ANGULAR[ch])
                assert msg.startswith(f"x: channel '{ch}' {said}"), (name, ch, msg)


def test_every_angle_in_degrees_is_named(gentle_elevator):
    """All angles and rates in degrees agree with each other; the accelerations do not."""
    data = gentle_elevator.data.copy()
    for ch in ("alpha", "theta", "q", "qdot"):
        data[ch] = np.degrees(data[ch])
    d = diagnose(data)
    assert d.best == (("alpha", "theta", "q", "qdot"), DEG) and d.refuses


def test_noise_alone_decides_nothing(gentle_elevator):
    """A record whose motion drowns in noise (the relations explain little) is not refused, in
    whatever unit a still channel is: the thresholds stand against the noise level."""
    still = gentle_elevator.data.copy()
    for ch in ("alpha", "theta", "q", "qdot"):
        still[ch] = still[ch].iloc[0]
    rec = add_noise(FlightRecord(still, gentle_elevator.meta, "still"), 5.0, seed=4, channels=["ax", "az"])
    rng = np.random.default_rng(5)
    data = rec.data.copy()
    for ch in ("alpha", "theta", "q", "qdot"):
        data[ch] = data[ch] + rng.normal(0.0, 1e-3, len(data))
    for factor in (1.0, 1 / DEG, DEG):
        x = data.copy()
        x["q"] = x["q"] * factor
        assert not diagnose(x).refuses


def test_csv_record_on_the_command_line(cli, gentle_elevator, tmp_path):
    data = gentle_elevator.data.copy()
    data["q"] = np.degrees(data["q"])
    FlightRecord(data, gentle_elevator.meta, "qdeg").write(tmp_path / "qdeg")
    r = cli("estimate", tmp_path / "qdeg.csv", "--method", "ls", "-o", tmp_path / "est.json")
    assert r.returncode == 2 and not (tmp_path / "est.json").exists()
    assert r.stderr.count("\n") == 1 and "flightid: error: qdeg: channel 'q' is in deg/s, not rad/s" in r.stderr


def test_import_with_a_map_that_declares_the_wrong_unit(gentle_elevator, tmp_path):
    """A column map that calls a deg/s column rad/s: the import names the channel."""
    from flightid.importers import import_file

    table = gentle_elevator.data.copy()
    table["q"] = np.degrees(table["q"])
    table.to_csv(tmp_path / "flight.csv", index=False)
    cmap = {"columns": {c: {"column": c, "unit": u} for c, u in
                        {"t": "s", "V": "m/s", "alpha": "rad", "q": "rad/s", "theta": "rad", "qdot": "rad/s^2",
                         "ax": "m/s^2", "az": "m/s^2", "de": "rad", "rho": "kg/m^3"}.items()},
            "aircraft": gentle_elevator.meta["aircraft"]}
    (tmp_path / "map.json").write_text(json.dumps(cmap))
    with pytest.raises(FlightIDError, match="channel 'q' is in deg/s, not rad/s"):
        import_file(tmp_path / "flight.csv", column_map=tmp_path / "map.json")


@pytest.mark.slow
def test_jsbsim_records_pass_with_room():
    """The JSBSim ATTAS, both axes, noisy and in turbulence: never refused, no wrong hypothesis
    within half the refusing margin."""
    from flightid.manoeuvres import preset
    from flightid.simulation.jsbsim import simulate_jsbsim

    for rec in (simulate_jsbsim(preset("elv3211"), 160.0), simulate_jsbsim(preset("combined"), 180.0, noise_pct=5.0),
                simulate_jsbsim(preset("case5"), 160.0, turbulence="moderate")):
        rec.check()
        assert diagnose(rec.data).largest_alternative_margin() < MIN_MARGIN / 2


@pytest.mark.slow
def test_real_attas_records_pass_and_a_rate_already_in_radians_is_named(tmp_path):
    """The real ATTAS flights pass (the quasi-steady stall too, its heading folded to 0-180 deg);
    the elevator flight's file with QRGY stored in rad/s (the importer converts it from deg/s
    once more) is refused naming q."""
    from scipy.io import savemat

    from flightid.importers import import_file
    from flightid.importers.attas import ATTAS_COLUMNS
    from flightid.importers.sources import load_mat
    from test_importers import ATTAS_DIR

    if not ATTAS_DIR.exists():
        pytest.skip(f"ATTAS reference data not found at {ATTAS_DIR}")
    for name in ("fAttasElv1", "fAttasAilRud1"):
        for rec in import_file(ATTAS_DIR / f"{name}.mat"):
            assert diagnose(rec.data).largest_alternative_margin() < MIN_MARGIN / 2, rec.name
    assert not diagnose(_stall(ATTAS_DIR / "fAttas_qst01.asc").data).refuses  # heading folded to 0-180 deg
    mat = next(v for v in load_mat(ATTAS_DIR / "fAttasElv1.mat").values()
               if isinstance(v, np.ndarray) and v.ndim == 2 and v.shape[1] == len(ATTAS_COLUMNS)).copy()
    mat[:, ATTAS_COLUMNS.index("QRGY")] *= DEG
    savemat(tmp_path / "fAttasElv1.mat", {"fAttasElv1": mat})
    with pytest.raises(FlightIDError, match="channel 'q' is 57 times too small for rad/s"):
        import_file(tmp_path / "fAttasElv1.mat")


def test_a_yaw_rate_in_deg_per_s_without_a_heading(fast_records):
    """Without psi the yaw rate's other relation (the side-force kinematics of beta) names it."""
    rec = fast_records["case5"]
    data = rec.data.drop(columns=["psi"])
    data["r"] = np.degrees(data["r"])
    assert np.max(np.abs(data["r"])) < PLAUSIBLE_RADIANS["r"]
    with pytest.raises(FlightIDError, match="channel 'r' is in deg/s, not rad/s: the side-force kinematics of beta"):
        FlightRecord(data, rec.meta, "x").check("ls")


def _stall(path):
    """The quasi-steady stall record (the 45 ATTAS columns as text) through the importer's table."""
    import pandas as pd

    from flightid.importers.attas import ATTAS_COLUMNS, CHANNEL_MAP

    m = np.loadtxt(path)
    cols = {n: m[:, i] for i, n in enumerate(ATTAS_COLUMNS)}
    return FlightRecord(pd.DataFrame({ch: np.asarray(f(cols), float) for ch, f in CHANNEL_MAP.items()}), {}, "stall")
