"""The data contract: record and estimate files, and every validation rule with its message."""

from __future__ import annotations

import hashlib
import json
import os
import threading

import numpy as np
import pandas as pd
import pytest

from flightid.aircraft import ATTAS, AircraftConstants, get_aircraft
from flightid.errors import FlightIDError
from flightid.records import (LATERAL_PARAMETERS, MIN_SAMPLES, Estimate, FlightRecord, atomic_write, read_records,
                              record_paths)


def sha(path) -> str:
    return hashlib.sha256(open(path, "rb").read()).hexdigest()


def write_raw(tmp_path, name, data: pd.DataFrame, meta) -> str:
    """A record written by hand (not by flightid): NAME.csv + NAME.json."""
    data.to_csv(tmp_path / f"{name}.csv", index=False)
    (tmp_path / f"{name}.json").write_text(meta if isinstance(meta, str) else json.dumps(meta))
    return str(tmp_path / f"{name}.csv")


@pytest.fixture()
def good(case5_record):
    return case5_record.copy()


def message(excinfo) -> str:
    msg = str(excinfo.value)
    assert "\n" not in msg and len(msg) < 300
    return msg


# ---- files ------------------------------------------------------------------------------
def test_round_trip_preserves_channels_and_sidecar(good, tmp_path):
    csv_path, json_path = good.write(tmp_path / "r")
    assert (csv_path.name, json_path.name) == ("r.csv", "r.json")
    header = csv_path.read_text().splitlines()[0].split(",")
    assert header[0] == "t" and "ay" in header
    back = FlightRecord.read(tmp_path / "r.csv")
    assert back.name == "r"
    assert list(back.data.columns) == list(good.data.columns)
    np.testing.assert_allclose(back.data.to_numpy(), good.data.to_numpy(), rtol=1e-11, atol=1e-300)
    assert back.meta["truth"] == good.meta["truth"]
    assert back.aircraft == ATTAS
    for spelling in ("r", "r.json", tmp_path / "r"):
        FlightRecord.read(tmp_path / spelling if isinstance(spelling, str) else spelling)
    assert record_paths("a/b.csv") == record_paths("a/b")


def test_sidecar_naming_a_known_aircraft_only(good, tmp_path):
    path = write_raw(tmp_path, "named", good.data, {"aircraft": {"name": "attas"}})
    assert FlightRecord.read(path).aircraft == ATTAS
    assert get_aircraft("ATTAS") is ATTAS


def test_sidecar_aircraft_constants_of_another_aircraft(good, tmp_path):
    ac = {"name": "Other", "mass": 5000, "Ix": 1e4, "Iy": 2e4, "Iz": 3e4, "Ixz": -500, "S": 20, "s": 6,
          "moment_reference": [0.1, 0, 0], "wing_sweep": 0.3}
    rec = FlightRecord.read(write_raw(tmp_path, "other", good.data, {"aircraft": ac}))
    c = rec.aircraft
    assert (c.name, c.mass, c.Ixz, c.s, c.moment_reference) == ("Other", 5000.0, -500.0, 6.0, (0.1, 0.0, 0.0))
    assert c.extra == {"wing_sweep": 0.3} and c.to_dict()["wing_sweep"] == 0.3
    assert AircraftConstants.from_dict(c.to_dict()) == c


# ---- validation rules -------------------------------------------------------------------
def test_missing_channel_is_named(good):
    rec = FlightRecord(good.data.drop(columns=["ay"]), good.meta, "noay")
    with pytest.raises(FlightIDError) as e:
        rec.check("ls")
    assert "'ay'" in message(e) and "missing" in message(e) and "noay" in message(e)
    rec = FlightRecord(good.data.drop(columns=["beta", "dr"]), good.meta, "two")
    with pytest.raises(FlightIDError, match="channels 'beta', 'dr' missing, needed for ls"):
        rec.check("ls")
    with pytest.raises(FlightIDError, match="'phi'"):
        FlightRecord(good.data.drop(columns=["phi"]), good.meta, "x").check("oem")


def test_qbar_from_rho_and_v_or_missing(good):
    no_qbar = FlightRecord(good.data.drop(columns=["qbar"]), good.meta, "x")
    np.testing.assert_allclose(no_qbar["qbar"], good["qbar"], rtol=1e-12)
    no_qbar.check("ls")
    neither = FlightRecord(good.data.drop(columns=["qbar", "rho"]), good.meta, "x")
    with pytest.raises(FlightIDError, match="'rho'"):
        neither.check("ls")


def test_nan_and_inf_rows_are_listed(good):
    data = good.data.copy()
    data.loc[10:12, "beta"] = np.nan
    data.loc[40, "p"] = np.inf
    with pytest.raises(FlightIDError) as e:
        FlightRecord(data, good.meta, "holes").check("ls")
    msg = message(e)
    assert "4 row(s)" in msg and "rows 11-13, 41" in msg and "beta" in msg and "p" in msg


def test_nan_rows_in_a_csv_file(good, tmp_path):
    data = good.data.copy()
    data.loc[[5, 6, 200], "r"] = np.nan
    rec = FlightRecord.read(write_raw(tmp_path, "nan", data, good.meta))
    with pytest.raises(FlightIDError, match=r"rows 6-7, 201"):
        rec.check("ls")


def test_time_not_increasing(good):
    data = good.data.copy()
    data.loc[100, "t"] = data.loc[99, "t"]
    with pytest.raises(FlightIDError) as e:
        FlightRecord(data, good.meta, "x").check()
    assert "time not increasing at row 100" in message(e)
    data = good.data.iloc[::-1].reset_index(drop=True)
    with pytest.raises(FlightIDError, match="time not increasing"):
        FlightRecord(data, good.meta, "x").check()


def test_time_not_uniform(good):
    data = good.data.drop(index=[50, 51]).reset_index(drop=True)  # a gap of 3 samples
    with pytest.raises(FlightIDError) as e:
        FlightRecord(data, good.meta, "gap").check("ls")
    assert "not uniformly sampled" in message(e) and "row 50" in message(e)
    jitter = good.data.copy()
    jitter["t"] = jitter["t"] + np.random.default_rng(0).uniform(-1e-5, 1e-5, len(jitter))
    FlightRecord(jitter, good.meta, "jitter").check("ls")  # 0.03 % jitter is fine


def test_too_few_samples(good):
    short = FlightRecord(good.data.iloc[:MIN_SAMPLES - 1], good.meta, "short")
    with pytest.raises(FlightIDError, match=f"too few samples \\({MIN_SAMPLES - 1}\\)"):
        short.check("ls")
    FlightRecord(good.data.iloc[:MIN_SAMPLES], good.meta, "ok").check("ls")


@pytest.mark.parametrize("channel, unit", [("beta", "rad"), ("p", "rad/s"), ("phi", "rad"), ("da", "rad"),
                                           ("r", "rad/s")])
def test_degrees_are_refused(good, channel, unit):
    data = good.data.copy()
    data[channel] = np.degrees(data[channel])
    if channel == "r":  # case 5's r peaks at 3 deg/s: make it a stronger manoeuvre
        data[channel] *= 2
    with pytest.raises(FlightIDError) as e:
        FlightRecord(data, good.meta, "deg").check("ls")
    msg = message(e)
    assert f"'{channel}'" in msg and "degrees" in msg and unit in msg


@pytest.mark.parametrize("channel, value, unit", [("r", 1e30, "rad/s"), ("p", -600.0, "rad/s"),
                                                  ("beta", 250.0, "rad"), ("de", 120.0, "rad")])
def test_implausible_values_are_not_called_degrees(good, channel, value, unit):
    """Beyond the radian limit and beyond the channel's degree range too: not a unit mix-up."""
    data = good.data.copy()
    data.loc[57, channel] = value
    with pytest.raises(FlightIDError) as e:
        FlightRecord(data, good.meta, "odd").check("ls")
    msg = message(e)
    assert f"'{channel}' reaches {abs(value):.3g} at row 58, an implausible value in {unit}" in msg, msg
    assert "radians are expected" not in msg


def test_a_value_in_the_degree_range_is_still_called_degrees(good):
    data = good.data.copy()
    data.loc[57, "r"] = 350.0  # deg/s: a plausible rate in degrees, not in radians
    with pytest.raises(FlightIDError, match="'r' reaches 350, implausible in rad/s: degrees where radians"):
        FlightRecord(data, good.meta, "deg").check("ls")


def test_non_positive_airspeed(good):
    data = good.data.copy()
    data.loc[3, "V"] = 0.0
    with pytest.raises(FlightIDError, match="'V'"):
        FlightRecord(data, good.meta, "x").check("ls")


def test_missing_sidecar(good, tmp_path):
    good.data.to_csv(tmp_path / "lonely.csv", index=False)
    with pytest.raises(FlightIDError) as e:
        FlightRecord.read(tmp_path / "lonely.csv")
    assert "sidecar missing" in message(e) and "lonely.json" in message(e)
    with pytest.raises(FlightIDError, match="record file not found"):
        FlightRecord.read(tmp_path / "nothing.csv")


@pytest.mark.parametrize("text, expect", [
    ('{"aircraft": {"name": "ATTAS"}', "malformed sidecar"),        # truncated JSON
    ("[1, 2, 3]", "expected a JSON object"),
    ('{"source": "no aircraft"}', "no 'aircraft' section"),
    ('{"aircraft": "ATTAS"}', "must be an object"),
    ('{"aircraft": {"name": "X", "mass": 1, "Ix": 1}}', "missing Iy, Iz, Ixz, S, s"),
    ('{"aircraft": {"name": "X", "mass": "heavy", "Ix": 1, "Iy": 1, "Iz": 1, "Ixz": 0, "S": 1, "s": 1}}',
     "'mass' is not a number"),
    ('{"aircraft": {"name": "X", "mass": -1, "Ix": 1, "Iy": 1, "Iz": 1, "Ixz": 0, "S": 1, "s": 1}}',
     "'mass' must be positive"),
    ('{"aircraft": {"name": "ATTAS", "moment_reference": [1, 2]}}', None),  # a known name: constants by name
])
def test_malformed_sidecar(good, tmp_path, text, expect):
    path = write_raw(tmp_path, "bad", good.data, text)
    if expect is None:
        assert FlightRecord.read(path).aircraft == ATTAS
        return
    with pytest.raises(FlightIDError) as e:
        FlightRecord.read(path)
    assert expect in message(e)


def test_unknown_aircraft_without_constants(good, tmp_path):
    path = write_raw(tmp_path, "unknown", good.data, {"aircraft": {"name": "Cessna 172"}})
    with pytest.raises(FlightIDError) as e:
        FlightRecord.read(path)
    assert "unknown aircraft 'Cessna 172'" in message(e) and "ATTAS" in message(e)


def test_non_numeric_column_and_missing_time(good, tmp_path):
    data = good.data.copy()
    data["beta"] = data["beta"].astype(str)
    data.loc[3, "beta"] = "n/a?"
    with pytest.raises(FlightIDError, match="column 'beta' is not numeric"):
        FlightRecord.read(write_raw(tmp_path, "text", data, good.meta))
    with pytest.raises(FlightIDError, match="'t'"):
        FlightRecord.read(write_raw(tmp_path, "not", good.data.drop(columns=["t"]), good.meta))


@pytest.mark.parametrize("sep, said", [(";", "';'"), ("\t", "a tab"), ("|", "'|'")])
def test_other_separators_are_named(good, tmp_path, sep, said):
    good.data.to_csv(tmp_path / "semi.csv", index=False, sep=sep)
    (tmp_path / "semi.json").write_text(json.dumps(good.meta))
    with pytest.raises(FlightIDError) as e:
        FlightRecord.read(tmp_path / "semi.csv")
    assert message(e).startswith(f"semi.csv: columns are separated by {said}, a record's CSV uses commas")


def test_unknown_columns_are_carried_with_one_warning(good, tmp_path):
    path = write_raw(tmp_path, "extra", good.data.assign(oat=15.0), good.meta)
    with pytest.warns(UserWarning, match=r"extra.csv: column 'oat' not in the contract; carried along") as got:
        rec = FlightRecord.read(path)
    assert len(got) == 1 and rec["oat"][0] == 15.0
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a record of contract channels only reads silently
        FlightRecord.read(write_raw(tmp_path, "plain", good.data, good.meta))


# ---- outputs ----------------------------------------------------------------------------
def test_outputs_not_replaced_without_force(good, tmp_path):
    good.write(tmp_path / "r")
    before = sha(tmp_path / "r.csv"), sha(tmp_path / "r.json")
    other = good.with_channels(beta=good["beta"] * 0.5)
    with pytest.raises(FlightIDError) as e:
        other.write(tmp_path / "r")
    assert "exists" in message(e) and "--force" in message(e)
    assert (sha(tmp_path / "r.csv"), sha(tmp_path / "r.json")) == before
    other.write(tmp_path / "r", force=True)
    assert sha(tmp_path / "r.csv") != before[0]
    est = Estimate("ls", {k: {"value": 0.0, "std": None} for k in LATERAL_PARAMETERS})
    est.write(tmp_path / "e.json")
    with pytest.raises(FlightIDError, match="exists"):
        est.write(tmp_path / "e.json")
    est.write(tmp_path / "e.json", force=True)


def test_exclusive_writes_are_all_or_none(tmp_path):
    """Without force, a set of files is created only if none of them exists."""
    (tmp_path / "b.json").write_text("theirs")
    with pytest.raises(FlightIDError) as e:
        atomic_write({tmp_path / "a.csv": "mine", tmp_path / "b.json": "mine"}, force=False)
    assert message(e) == f"output {tmp_path / 'b.json'} exists; use --force to replace it"
    assert sorted(os.listdir(tmp_path)) == ["b.json"] and (tmp_path / "b.json").read_text() == "theirs"
    atomic_write({tmp_path / "a.csv": "mine", tmp_path / "b.json": "mine"}, force=True)
    assert (tmp_path / "b.json").read_text() == "mine"


@pytest.mark.parametrize("hard_links", [True, False])
def test_racing_writers_exactly_one_wins(tmp_path, monkeypatch, hard_links):
    """Twenty rounds of two threads writing the same pair at the same instant: each round one
    writer wins whole (both files are its own) and the other gets 'exists'. Also where the
    file system has no hard links (the O_EXCL claim)."""
    if not hard_links:
        def no_link(src, dst):
            raise PermissionError(1, "Operation not permitted")

        monkeypatch.setattr(os, "link", no_link)
    for round_ in range(20):
        gate, outcome = threading.Barrier(2), {}
        files = lambda who: {tmp_path / f"r{round_}.csv": who, tmp_path / f"r{round_}.json": who}  # noqa: E731

        def write(who):
            gate.wait()
            try:
                atomic_write(files(who), force=False)
                outcome[who] = "won"
            except FlightIDError as exc:
                outcome[who] = str(exc)

        threads = [threading.Thread(target=write, args=(who,)) for who in ("A", "B")]
        for t in threads:
            t.start()
        for t in threads:
            t.join(30)
        winners = [w for w, o in outcome.items() if o == "won"]
        assert len(winners) == 1, outcome
        loser = "B" if winners == ["A"] else "A"
        assert "exists; use --force" in outcome[loser]
        assert {p.read_text() for p in files("").keys()} == set(winners)
    assert len(os.listdir(tmp_path)) == 40  # no temporary files


def test_a_folder_is_no_output_file(good, tmp_path):
    (tmp_path / "r.json").mkdir()
    for force in (False, True):
        with pytest.raises(FlightIDError, match="output .*r.json is a folder"):
            good.write(tmp_path / "r", force=force)
        with pytest.raises(FlightIDError, match="is a folder"):
            atomic_write({tmp_path / "r.json": "x"}, force=force)
    assert sorted(os.listdir(tmp_path)) == ["r.json"]


def test_atomic_write_leaves_no_temporary_files(good, tmp_path):
    good.write(tmp_path / "r")
    Estimate("ls", {"Cl_p": {"value": -1.0, "std": 0.1}}).write(tmp_path / "e.json")
    assert sorted(os.listdir(tmp_path)) == ["e.json", "r.csv", "r.json"]
    # a failure while writing: the old file stays and no temporary file is left behind
    (tmp_path / "keep.txt").write_text("old")
    with pytest.raises(TypeError):
        atomic_write({tmp_path / "keep.txt": "new", tmp_path / "other.txt": 12345})
    assert (tmp_path / "keep.txt").read_text() == "old"
    assert sorted(os.listdir(tmp_path)) == ["e.json", "keep.txt", "r.csv", "r.json"]


def test_reading_and_estimating_leave_the_inputs_unmodified(good, tmp_path):
    from flightid.estimators.least_squares import LeastSquares

    good.write(tmp_path / "r")
    before = sha(tmp_path / "r.csv"), sha(tmp_path / "r.json")
    recs = read_records([tmp_path / "r.csv"])
    LeastSquares().fit(recs[0]).write(tmp_path / "e.json")
    assert (sha(tmp_path / "r.csv"), sha(tmp_path / "r.json")) == before
    assert sorted(os.listdir(tmp_path)) == ["e.json", "r.csv", "r.json"]


def test_estimate_file_format(tmp_path):
    params = {k: {"value": 0.1 * i, "std": 0.01} for i, k in enumerate(LATERAL_PARAMETERS)}
    params["Cn_da"] = {"value": 0.0, "std": None, "identifiable": False}
    est = Estimate("ls", params, "case5", {"samples": np.int64(501)}, fit={"Cl": {"R2": float("nan")}},
                   warnings=["one"], timing_s=0.25, record_path="/data/case5.csv")
    path = est.write(tmp_path / "e.json")
    raw = json.loads(path.read_text())  # standard JSON: NaN written as null, numpy ints as ints
    assert set(raw) == {"method", "record", "record_path", "parameters", "fit", "warnings", "timing_s",
                        "options", "diagnostics"}
    assert raw["fit"]["Cl"]["R2"] is None and raw["diagnostics"]["samples"] == 501
    assert raw["record"] == "case5" and raw["record_path"] == "/data/case5.csv"
    back = Estimate.read(path)
    assert back.warnings == ["one"] and back.timing_s == 0.25 and back.record_path == "/data/case5.csv"
    assert back.identifiable("Cn_da") is False and back.std("Cn_da") is None
    assert back.value("Cl_p") == pytest.approx(params["Cl_p"]["value"])
    assert back.to_frame().loc["Cn_da", "identifiable"] == False  # noqa: E712
    (tmp_path / "bad.json").write_text('{"method": "ls"}')
    with pytest.raises(FlightIDError, match="not an estimate"):
        Estimate.read(tmp_path / "bad.json")
    with pytest.raises(FlightIDError, match="not found"):
        Estimate.read(tmp_path / "missing.json")


def test_window(good):
    w = good.window(2.0, 5.0)
    assert w.t[0] == pytest.approx(2.0) and w.t[-1] == pytest.approx(5.0) and len(w) == 76
    assert w.meta["window"] == [2.0, 5.0]
    with pytest.raises(FlightIDError, match="outside the record"):
        good.window(30.0, 40.0)


# ---- degrees below the magnitude limits: tests/test_kinematic_units.py


def test_a_table_that_passed_is_remembered_by_its_content(case5_record, monkeypatch):
    """check_frame checks a table once: the same content again passes from memory (here the
    kinematic check is made to refuse everything and is not reached), a changed value is checked."""
    from flightid.records import checks

    rec = case5_record.copy()
    rec.check("ls")

    def refuse(data, name):
        raise FlightIDError(f"{name}: checked again")

    monkeypatch.setattr(checks, "check_units_by_kinematics", refuse)
    rec.copy().check("ls")  # equal content: remembered
    changed = rec.copy()
    changed.data.loc[5, "beta"] += 1e-6
    with pytest.raises(FlightIDError, match="checked again"):
        changed.check("ls")
    changed.data.loc[5, "beta"] = np.nan
    with pytest.raises(FlightIDError, match="NaN"):
        changed.check("ls")
