"""Import: the ATTAS .mat format (when ../shared is present) and CSV with a column map."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from flightid.errors import FlightIDError
from flightid.importers import import_file
from flightid.records import FlightRecord

SHARED = Path(__file__).resolve().parents[1].parent / "shared"
ATTAS_DIR = SHARED / "reference" / "attas"


def needs_attas(test):
    """The real ATTAS records beside the repository: skipped without them, and in the slow set."""
    skip = pytest.mark.skipif(not ATTAS_DIR.exists(), reason=f"ATTAS reference data not found at {ATTAS_DIR}")
    return pytest.mark.slow(skip(test))


@needs_attas
def test_attas_split_units_and_sidecar():
    path = ATTAS_DIR / "fAttasAilRud1.mat"
    digest = hashlib.sha256(path.read_bytes()).hexdigest()
    recs = import_file(path)
    assert hashlib.sha256(path.read_bytes()).hexdigest() == digest  # input untouched
    assert [len(r) for r in recs] == [751, 751]
    assert recs[0].t[0] == pytest.approx(50.08) and recs[0].t[-1] == pytest.approx(80.08)
    assert recs[1].t[0] == pytest.approx(110.16) and recs[1].t[-1] == pytest.approx(140.16)
    from scipy.io import loadmat

    raw = loadmat(str(path))["fAttasAilRud1"]
    d2r = np.pi / 180
    a = recs[0]
    assert np.allclose(a["p"], raw[:751, 6] * d2r)
    assert np.allclose(a["da"], 0.5 * (raw[:751, 28] - raw[:751, 27]) * d2r)
    assert np.allclose(a["h"], raw[:751, 15] * 0.3048)
    assert np.allclose(a["pdot"], raw[:751, 16] * d2r)
    assert a.meta["aircraft"]["moment_reference"] == [-0.02, -0.01, -0.12]
    assert a.meta["sensors"] == {"accel_position": [-1.010, 0.886, 0.103], "flow_position": [13.080, -0.010, -0.027]}
    assert "nose boom" in a.meta["source"] and "part 1 of 2" in a.meta["source"]
    # where the flight was (the reconstruction's normal gravity): the file's mean PHLAT/LALON
    assert a.meta["condition"]["latitude_deg"] == pytest.approx(np.mean(raw[:, 34]))
    assert a.meta["condition"]["longitude_deg"] == pytest.approx(np.mean(raw[:, 35]))
    assert 53.0 < a.meta["condition"]["latitude_deg"] < 53.2
    for r in recs:
        r.validate("reconstruct")


@needs_attas
def test_attas_control_signs_match_contract():
    """Positive da rolls left (Cl_da < 0), positive dr yaws left (Cn_dr < 0): regress the
    measured angular accelerations on beta, p, r, da, dr."""
    for rec in import_file(ATTAS_DIR / "fAttasAilRud1.mat"):
        X = np.column_stack([np.ones(len(rec)), rec["beta"], rec["p"], rec["r"], rec["da"], rec["dr"]])
        cp = np.linalg.lstsq(X, rec["pdot"], rcond=None)[0]
        cr = np.linalg.lstsq(X, rec["rdot"], rcond=None)[0]
        assert cp[4] < 0 and cr[5] < 0


@needs_attas
def test_attas_window_and_cli(tmp_path, cli):
    recs = import_file(ATTAS_DIR / "fAttasAilRud1.mat", start=60.0, end=75.0)
    assert len(recs) == 1 and recs[0].t[0] >= 60.0 and recs[0].t[-1] <= 75.0
    r = cli("import", ATTAS_DIR / "fAttasAilRud1.mat", "--format", "attas", "-o", tmp_path / "ar")
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "ar_1.csv").exists() and (tmp_path / "ar_2.json").exists()
    rec = FlightRecord.read(tmp_path / "ar_2.csv")
    assert rec.t[0] == pytest.approx(110.16)
    r = cli("import", ATTAS_DIR / "fAttasElv1.mat", "-o", tmp_path / "elv")
    assert r.returncode == 0 and (tmp_path / "elv.csv").exists()


def _csv_file(tmp_path, jump=False):
    n = 120
    t = np.arange(n) * 0.05
    if jump:
        t[60:] += 20.0
    df = pd.DataFrame({"TIME": t, "TAS_KT": np.full(n, 250.0), "AOA": np.full(n, 3.0), "SIDESLIP": np.sin(t),
                       "P": np.full(n, 5.0), "R": np.zeros(n), "AIL_R": np.full(n, 4.0), "AIL_L": np.full(n, -2.0),
                       "RUD": np.full(n, 1.0), "ALT_FT": np.full(n, 10000.0), "AY_G": np.full(n, 0.1),
                       "RHO": np.full(n, 0.9)})
    path = tmp_path / "flight.csv"
    df.to_csv(path, index=False)
    cmap = {"columns": {"t": "TIME", "V": {"column": "TAS_KT", "unit": "kt"},
                        "alpha": {"column": "AOA", "unit": "deg"}, "beta": {"column": "SIDESLIP", "unit": "deg"},
                        "p": {"column": "P", "unit": "deg/s"}, "r": {"column": "R", "unit": "deg/s"},
                        "da": {"columns": ["AIL_R", "AIL_L"], "weights": [0.5, -0.5], "unit": "deg"},
                        "dr": {"column": "RUD", "unit": "deg", "scale": -1.0},
                        "h": {"column": "ALT_FT", "unit": "ft"}, "ay": {"column": "AY_G", "unit": "g"},
                        "rho": "RHO"},
            "aircraft": "ATTAS", "sensors": {"accel_position": [1.0, 0.0, 0.0]}, "source": "test csv"}
    mpath = tmp_path / "map.json"
    mpath.write_text(json.dumps(cmap))
    return path, mpath, cmap


def test_csv_with_map(tmp_path):
    path, mpath, _ = _csv_file(tmp_path)
    before = path.read_bytes()
    (rec,) = import_file(path, column_map=mpath)
    assert path.read_bytes() == before
    d2r = np.pi / 180
    assert np.allclose(rec["V"], 250 * 0.514444)
    assert np.allclose(rec["alpha"], 3 * d2r) and np.allclose(rec["p"], 5 * d2r)
    assert np.allclose(rec["da"], 3 * d2r) and np.allclose(rec["dr"], -1 * d2r)
    assert np.allclose(rec["h"], 3048.0) and np.allclose(rec["ay"], 0.980665)
    assert rec.meta["aircraft"]["name"] == "ATTAS" and rec.meta["sensors"]["accel_position"] == [1.0, 0.0, 0.0]
    rec.validate("regressors")


def test_csv_time_jump_splits(tmp_path):
    path, mpath, _ = _csv_file(tmp_path, jump=True)
    recs = import_file(path, column_map=mpath)
    assert [len(r) for r in recs] == [60, 60]
    assert recs[1].t[0] == pytest.approx(23.0)


def test_cli_import_writes_all_parts_or_none(tmp_path, cli):
    path, mpath, _ = _csv_file(tmp_path, jump=True)
    (tmp_path / "part_2.json").write_text("{}")  # one of the four files is in the way
    r = cli("import", path, "--map", mpath, "-o", tmp_path / "part")
    assert r.returncode == 2 and r.stderr.strip() == (
        f"flightid: error: output {tmp_path / 'part_2.json'} exists; use --force to replace it"), r.stderr
    assert not (tmp_path / "part_1.csv").exists() and not (tmp_path / "part_1.json").exists()
    r = cli("import", path, "--map", mpath, "-o", tmp_path / "part", "--force")
    assert r.returncode == 0, r.stderr
    assert [len(FlightRecord.read(tmp_path / f"part_{k}.csv")) for k in (1, 2)] == [60, 60]
    assert "t = 23-25.95 s" in r.stdout


def test_csv_with_another_separator(tmp_path):
    path, mpath, cmap = _csv_file(tmp_path)
    pd.read_csv(path).to_csv(path, index=False, sep=";")
    with pytest.raises(FlightIDError) as e:
        import_file(path, column_map=mpath)
    assert str(e.value).startswith("flight.csv: columns are separated by ';', not by the map's delimiter ','")
    (rec,) = import_file(path, column_map=dict(cmap, delimiter=";"))
    assert np.allclose(rec["V"], 250 * 0.514444)


def test_csv_map_errors(tmp_path):
    path, mpath, cmap = _csv_file(tmp_path)
    with pytest.raises(FlightIDError, match="column map"):
        import_file(path)
    bad = json.loads(json.dumps(cmap))
    bad["columns"]["V"]["unit"] = "deg"
    with pytest.raises(FlightIDError, match="does not convert"):
        import_file(path, column_map=bad)
    bad = json.loads(json.dumps(cmap))
    bad["columns"]["beta"] = "NOPE"
    with pytest.raises(FlightIDError, match="'NOPE'"):
        import_file(path, column_map=bad)
    bad = json.loads(json.dumps(cmap))
    bad["columns"]["gamma"] = "RHO"
    with pytest.raises(FlightIDError, match="not a contract channel"):
        import_file(path, column_map=bad)
    with pytest.raises(FlightIDError, match="no samples in the window"):
        import_file(path, column_map=mpath, start=100.0)


def test_wrong_file_for_attas(tmp_path):
    f = tmp_path / "x.mat"
    f.write_bytes(b"not a mat file")
    with pytest.raises(FlightIDError, match="cannot read"):
        import_file(f)
