"""Import: the ATTAS .mat format (when ../shared is present) and CSV with a column map."""

from __future__ import annotations

import hashlib
import json
import sys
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
        r.check("reconstruct")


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
    rec.check("regressors")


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


# ---- another aircraft's elevator flight: CSV, .mat (flat, struct), Parquet through one map ----

#: Another aircraft (constants unlike the ATTAS's) and its engines, as its column map gives them.
OTHER_AIRCRAFT = {"name": "Testjet", "mass": 24500.0, "Ix": 2.1e5, "Iy": 3.9e5, "Iz": 5.6e5, "Ixz": 1.7e4,
                  "S": 77.4, "s": 12.2, "cbar": 3.42, "moment_reference": [0.15, 0.0, -0.08]}
OTHER_ENGINES = {"thrust_position": [-4.2, 0.0, 0.85], "thrust_inclination": 0.045}
OTHER_SENSORS = {"accel_position": [0.6, 0.0, 0.25]}
LBF = 0.45359237 * 9.80665
#: the longitudinal channels the files carry, and how they are stored: (file column, unit, factor
#: from SI to the stored unit, map entry)
STORED = {
    "t": ("TIME", 1.0, "TIME"),
    "V": ("VTAS_KT", 3600 / 1852, {"column": "VTAS_KT", "unit": "kt"}),
    "alpha": ("AOA_DEG", 180 / np.pi, {"column": "AOA_DEG", "unit": "deg"}),
    "q": ("Q_DPS", 180 / np.pi, {"column": "Q_DPS", "unit": "deg/s"}),
    "qdot": ("QDOT_DPS2", 180 / np.pi, {"column": "QDOT_DPS2", "unit": "deg/s^2"}),
    "theta": ("THETA_DEG", 180 / np.pi, {"column": "THETA_DEG", "unit": "deg"}),
    "ax": ("AX_G", 1 / 9.80665, {"column": "AX_G", "unit": "g"}),
    "az": ("AZ_FTS2", 1 / 0.3048, {"column": "AZ_FTS2", "unit": "ft/s^2"}),
    "de": ("ELEV_DEG", -180 / np.pi, {"column": "ELEV_DEG", "unit": "deg", "scale": -1.0}),  # trailing edge up +
    "rho": ("RHO_SLUGFT3", 1 / 515.378818, {"column": "RHO_SLUGFT3", "unit": "slug/ft^3"}),
    "h": ("ALT_FT", 1 / 0.3048, {"column": "ALT_FT", "unit": "ft"}),
}
LONGITUDINAL_ONLY = tuple(STORED) + ("thrust",)


@pytest.fixture(scope="module")
def elevator_flight():
    """A noiseless JSBSim elevator 3-2-1-1 (its longitudinal channels), the same channels in the
    units and columns a flight-test file would store them in (thrust per engine in lbf), and
    the column map that brings them back."""
    from flightid.manoeuvres import preset
    from flightid.simulation import simulate

    rec = simulate(preset("elv3211"), model="jsbsim", speed_kts=200.0, noise_pct=0.0)
    stored = {col: rec[ch] * factor for ch, (col, factor, _) in STORED.items()}
    stored["FN_1_LBF"] = 0.5 * rec["thrust"] / LBF
    stored["FN_2_LBF"] = 0.5 * rec["thrust"] / LBF
    columns = {ch: spec for ch, (_, _, spec) in STORED.items()}
    columns["thrust"] = {"columns": ["FN_1_LBF", "FN_2_LBF"], "unit": "lbf"}
    cmap = {"columns": columns, "aircraft": OTHER_AIRCRAFT, "engines": OTHER_ENGINES, "sensors": OTHER_SENSORS,
            "source": "another aircraft's elevator flight"}
    original = FlightRecord(rec.data[list(LONGITUDINAL_ONLY)].copy(),
                            {"aircraft": OTHER_AIRCRAFT, "engines": OTHER_ENGINES, "sensors": OTHER_SENSORS}, "elv")
    return original, pd.DataFrame(stored), cmap


def _struct_map(cmap, prefix):
    """The map with every column named as a field of the struct ``prefix``."""
    cols = {}
    for ch, spec in cmap["columns"].items():
        spec = {"column": spec} if isinstance(spec, str) else dict(spec)
        if "column" in spec:
            spec["column"] = prefix + spec["column"]
        else:
            spec["columns"] = [prefix + c for c in spec["columns"]]
        cols[ch] = spec
    return dict(cmap, columns=cols)


def _same_record(imported, original):
    assert sorted(imported.data.columns) == sorted(original.data.columns)
    for ch in original.data.columns:
        np.testing.assert_allclose(imported[ch], original[ch], rtol=1e-12, atol=1e-12, err_msg=ch)
    assert imported.meta["aircraft"] == OTHER_AIRCRAFT
    assert imported.meta["engines"] == OTHER_ENGINES and imported.meta["sensors"] == OTHER_SENSORS


def _elevator_files(tmp_path, stored, cmap):
    """(file, map) of the same flight as CSV, flat .mat, struct .mat (field names with and
    without the struct's name) and, where pyarrow is installed, Parquet."""
    from scipy.io import savemat

    csv = tmp_path / "elv.csv"
    stored.to_csv(csv, index=False)
    flat, struct = tmp_path / "elv_flat.mat", tmp_path / "elv_struct.mat"
    savemat(flat, {c: stored[c].to_numpy() for c in stored})
    savemat(struct, {"flight": {c: stored[c].to_numpy() for c in stored}}, oned_as="column")
    files = [(csv, cmap), (flat, cmap), (struct, _struct_map(cmap, "flight.")), (struct, cmap)]
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        return files
    parquet = tmp_path / "elv.parquet"
    stored.to_parquet(parquet)
    return files + [(parquet, cmap)]


def test_another_aircraft_longitudinal_in_every_format(tmp_path, elevator_flight):
    """The same flight stored as CSV, .mat (flat and struct) and Parquet, in degrees, knots, feet,
    g, lbf per engine, comes back as the original channels, with the map's aircraft, engines and
    sensors; its CL, CD, Cm are the original's with thrust removed along the map's engines."""
    from flightid.coefficients import coefficient_table

    original, stored, cmap = elevator_flight
    expected = coefficient_table(original, axis="longitudinal")
    files = _elevator_files(tmp_path, stored, cmap)
    assert len(files) == 5  # pyarrow is in the test extra
    for path, m in files:
        (rec,) = import_file(path, column_map=m)
        assert rec.meta["import"]["format"] == path.suffix[1:], path
        _same_record(rec, original)
        got = coefficient_table(rec, axis="longitudinal")
        pd.testing.assert_frame_equal(got, expected, rtol=1e-10, atol=1e-12)
        assert got.attrs["notes"] == []


def test_map_engines_remove_the_thrust(tmp_path, elevator_flight):
    """Against the thrust taken through the CG along body x (no engines): the thrust line's
    moment z*Tx - x*Tz comes off Cm, and the inclination's force T (cos i - 1, 0, -sin i) off
    CX, CZ (CONVENTIONS.md), computed here by hand."""
    from flightid.coefficients import coefficient_table

    original, stored, cmap = elevator_flight
    stored.to_csv(tmp_path / "elv.csv", index=False)
    (rec,) = import_file(tmp_path / "elv.csv", column_map=cmap)
    no_engines = {k: v for k, v in cmap.items() if k != "engines"}
    (bare,) = import_file(tmp_path / "elv.csv", column_map=dict(no_engines, aircraft=dict(OTHER_AIRCRAFT, moment_reference=[0, 0, 0])))
    (lined,) = import_file(tmp_path / "elv.csv", column_map=dict(cmap, aircraft=dict(OTHER_AIRCRAFT, moment_reference=[0, 0, 0])))
    with_line, at_cg = coefficient_table(lined, axis="longitudinal"), coefficient_table(bare, axis="longitudinal")
    assert at_cg.attrs["notes"] == ["no sidecar 'engines': thrust taken through the CG along body x"]
    T, alpha, qS = rec["thrust"], rec["alpha"], rec["qbar"] * OTHER_AIRCRAFT["S"]
    (x, _, z), i = OTHER_ENGINES["thrust_position"], OTHER_ENGINES["thrust_inclination"]
    Tx, Tz = T * np.cos(i), -T * np.sin(i)
    # the moment reference is the CG here: the force change moves no moment
    np.testing.assert_allclose(with_line["Cm"] - at_cg["Cm"], -(z * Tx - x * Tz) / (qS * OTHER_AIRCRAFT["cbar"]),
                               rtol=1e-9, atol=1e-12)
    dCX, dCZ = -(Tx - T) / qS, -Tz / qS
    np.testing.assert_allclose(with_line["CL"] - at_cg["CL"], dCX * np.sin(alpha) - dCZ * np.cos(alpha), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(with_line["CD"] - at_cg["CD"], -dCX * np.cos(alpha) - dCZ * np.sin(alpha), rtol=1e-9, atol=1e-12)
    assert float(np.max(np.abs(with_line["Cm"] - at_cg["Cm"]))) > 1e-3  # the thrust line matters here


def test_longitudinal_only_record_stages(tmp_path, elevator_flight):
    """No beta, p, r, ay, da, dr: valid for the longitudinal stages, refused for the lateral ones
    by a one-line error naming the missing channels; the longitudinal stages need the chord."""
    from flightid.coefficients import regressor_table

    original, stored, cmap = elevator_flight
    stored.to_csv(tmp_path / "elv.csv", index=False)
    (rec,) = import_file(tmp_path / "elv.csv", column_map=cmap)
    rec.check("longitudinal coefficients")
    rec.check("longitudinal regressors")
    assert list(regressor_table(rec, axis="longitudinal").columns) == ["alpha", "alpha2", "q", "de"]
    for stage in ("ls", "delta", "regressors"):
        with pytest.raises(FlightIDError) as e:
            rec.check(stage)
        assert str(e.value) == f"elv: channels 'beta', 'p', 'r', 'da', 'dr' missing, needed for {stage}"
    with pytest.raises(FlightIDError) as e:
        rec.check("reconstruct")
    assert str(e.value) == "elv: channels 'beta', 'p', 'r', 'phi', 'ay' missing, needed for reconstruct"
    with pytest.raises(FlightIDError) as e:
        rec.check("coefficients")
    assert str(e.value) == "elv: channels 'p', 'r', 'ay' missing, needed for coefficients"
    no_rho = FlightRecord(rec.data.drop(columns="rho"), rec.meta, "elv")
    with pytest.raises(FlightIDError) as e:
        no_rho.check("longitudinal coefficients")
    assert str(e.value) == "elv: channel 'rho' missing, needed for longitudinal coefficients"
    chordless = {k: v for k, v in OTHER_AIRCRAFT.items() if k != "cbar"}
    (rec,) = import_file(tmp_path / "elv.csv", column_map=dict(cmap, aircraft=chordless))
    rec.check()  # any stage that needs no chord
    for stage in ("longitudinal coefficients", "longitudinal regressors"):
        with pytest.raises(FlightIDError) as e:
            rec.check(stage)
        assert str(e.value) == f"elv: the sidecar's aircraft has no mean chord 'cbar', needed for {stage}"


def test_formats_told_by_content(tmp_path, elevator_flight):
    """A .mat or Parquet file under another name is read by what it is; --format overrides."""
    original, stored, cmap = elevator_flight
    for path, m in _elevator_files(tmp_path, stored, cmap)[1:]:
        renamed = tmp_path / f"{path.stem}.bin"
        renamed.write_bytes(path.read_bytes())
        (rec,) = import_file(renamed, column_map=m)
        _same_record(rec, original)
    with pytest.raises(FlightIDError, match="a mat import needs a column map"):
        import_file(tmp_path / "elv_flat.bin", format="mat")
    with pytest.raises(FlightIDError, match="cannot tell the format"):
        (tmp_path / "x.txt").write_text("a,b\n1,2\n")
        import_file(tmp_path / "x.txt", column_map=cmap)
    (rec,) = import_file(tmp_path / "elv.csv", format="csv", column_map=cmap)
    _same_record(rec, original)


def test_mat_and_parquet_errors(tmp_path, elevator_flight, monkeypatch):
    from scipy.io import savemat

    original, stored, cmap = elevator_flight
    n = len(stored)
    flat = tmp_path / "bad.mat"
    savemat(flat, {**{c: stored[c].to_numpy() for c in stored if c != "AOA_DEG"},
                   "AOA_DEG": np.ones((n, 3)), "Q_DPS": np.ones(n - 1)})
    with pytest.raises(FlightIDError) as e:
        import_file(flat, column_map=cmap)
    assert str(e.value).startswith(f"bad.mat: variable 'AOA_DEG' is a {n}x3 array, not a vector (vectors: ")
    m = dict(cmap, columns={k: v for k, v in cmap["columns"].items() if k != "alpha"})
    with pytest.raises(FlightIDError) as e:
        import_file(flat, column_map=m)
    assert str(e.value).startswith("bad.mat: the variables have different lengths: TIME 376, VTAS_KT 376, Q_DPS 375")
    with pytest.raises(FlightIDError, match=r"variable 'NOPE' not in the file \(vectors: "):
        import_file(flat, column_map=dict(m, columns=dict(m["columns"], t="NOPE")))
    # MATLAB v7.3 is HDF5: a header saying so, the HDF5 signature at byte 512
    v73 = tmp_path / "v73.mat"
    header = b"MATLAB 7.3 MAT-file, Platform: GLNXA64, Created on: Sat Dec 12 04:00:00 2026 HDF5 schema 1.00 ."
    v73.write_bytes(header.ljust(116, b" ") + b"\0" * 8 + b"\x00\x02IM" + b"\0" * 384 + b"\x89HDF\r\n\x1a\n" + b"\0" * 64)
    for kw in ({}, {"column_map": cmap}):
        with pytest.raises(FlightIDError) as e:
            import_file(v73, **kw)
        assert str(e.value) == ("v73.mat: a MATLAB v7.3 (HDF5) file, which flightid does not read; "
                                "save it with save(..., '-v7')")
    stored.to_parquet(tmp_path / "elv.parquet")
    monkeypatch.setitem(sys.modules, "pyarrow", None)  # an import of it now fails, as without pyarrow
    monkeypatch.setitem(sys.modules, "pyarrow.parquet", None)
    with pytest.raises(FlightIDError) as e:
        import_file(tmp_path / "elv.parquet", column_map=cmap)
    assert str(e.value) == ("elv.parquet: reading Parquet needs pyarrow: pip install pyarrow "
                            "(or pip install 'flightid[parquet]')")


def test_map_engines_and_thrust_unit_checked(tmp_path, elevator_flight):
    original, stored, cmap = elevator_flight
    stored.to_csv(tmp_path / "elv.csv", index=False)
    with pytest.raises(FlightIDError) as e:
        import_file(tmp_path / "elv.csv", column_map=dict(cmap, engines={"thrust_position": [1.0, 0.0]}))
    assert str(e.value) == ("elv: sidecar engines.thrust_position must be [x, y, z] in metres "
                            "and engines.thrust_inclination a number of radians")
    bad = json.loads(json.dumps(cmap))
    bad["columns"]["thrust"]["unit"] = "kt"
    with pytest.raises(FlightIDError, match="channel 'thrust' is in N; unit 'kt' does not convert to it"):
        import_file(tmp_path / "elv.csv", column_map=bad)


def test_cli_imports_a_mat_file_through_a_map(tmp_path, cli, elevator_flight):
    original, stored, cmap = elevator_flight
    path = _elevator_files(tmp_path, stored, cmap)[1][0]
    assert path.name == "elv_flat.mat"
    (tmp_path / "map.json").write_text(json.dumps(cmap))
    r = cli("import", path, "--map", tmp_path / "map.json", "-o", tmp_path / "out")
    assert r.returncode == 0, r.stderr
    rec = FlightRecord.read(tmp_path / "out.csv")
    np.testing.assert_allclose(rec["thrust"], original["thrust"], rtol=1e-11)
    assert rec.meta["engines"] == OTHER_ENGINES
    r = cli("import", path, "--format", "attas", "--map", tmp_path / "map.json", "-o", tmp_path / "out2")
    assert r.returncode == 2 and r.stderr.strip() == (
        "flightid: error: --map is for the formats csv, mat, parquet; the ATTAS format has its own fixed columns")


@needs_attas
def test_attas_elevator_longitudinal(tmp_path, cli):
    """fAttasElv1: thrust = FN_L + FN_R (two engines of about 9 kN at this trim), de, qdot, h in SI,
    the engines' thrust line between the two engines, valid for the longitudinal stages."""
    from scipy.io import loadmat

    path = ATTAS_DIR / "fAttasElv1.mat"
    (rec,) = import_file(path)
    raw = loadmat(str(path))["fAttasElv1"]
    d2r = np.pi / 180
    np.testing.assert_array_equal(rec["thrust"], raw[:, 36] + raw[:, 37])
    assert 8.5e3 < raw[:, 36].mean() < 9.8e3 and 8.5e3 < raw[:, 37].mean() < 9.8e3
    assert rec["thrust"].mean() == pytest.approx(18511.5, abs=1.0)
    assert np.allclose(rec["de"], raw[:, 21] * d2r) and np.allclose(rec["qdot"], raw[:, 17] * d2r)
    assert np.allclose(rec["h"], raw[:, 15] * 0.3048)
    assert rec.meta["engines"] == {"thrust_position": [-1.343, 0.0, -0.652], "thrust_inclination": 0.0}
    for stage in ("longitudinal coefficients", "longitudinal regressors", "reconstruct"):
        rec.check(stage)
    r = cli("import", path, "-o", tmp_path / "elv")
    assert r.returncode == 0, r.stderr
    assert json.loads((tmp_path / "elv.json").read_text())["engines"] == rec.meta["engines"]


def test_a_folder_is_no_input(tmp_path):
    for fmt in (None, "attas", "mat"):
        with pytest.raises(FlightIDError) as e:
            import_file(tmp_path, format=fmt, column_map=None if fmt != "mat" else {"columns": {"t": "T"}, "aircraft": "ATTAS"})
        assert str(e.value) == f"cannot read {tmp_path}: Is a directory"


@needs_attas
def test_attas_stall_text_with_and_without_header(tmp_path, cli):
    """fAttas_qst01.asc: the 45 columns in the .mat units but HQNH m and PSTAT Pa; the header file
    gives the same record (its names checked; its angles and rates, which its header calls
    degrees, found in radians by the kinematics)."""
    plain, header = ATTAS_DIR / "fAttas_qst01.asc", ATTAS_DIR / "fAttas_qst01_withHeader.asc"
    raw = np.loadtxt(plain)
    (rec,) = import_file(plain)
    assert len(rec) == 3001 and rec.t[-1] == pytest.approx(120.0)
    d2r = np.pi / 180
    assert np.allclose(rec["alpha"], raw[:, 12] * d2r) and np.allclose(rec["q"], raw[:, 7] * d2r)
    assert np.allclose(rec["h"], raw[:, 15])  # metres already
    assert 5000 < rec["h"].min() and rec["h"].max() < 5500
    assert np.allclose(rec["de"], raw[:, 21] * d2r) and np.allclose(rec["thrust"], raw[:, 36] + raw[:, 37])
    (hrec,) = import_file(header)
    for ch in ("alpha", "q", "theta", "de", "h", "V", "az", "thrust"):
        assert np.allclose(hrec[ch], rec[ch], rtol=1e-6, atol=1e-9), ch
    assert "radians" in hrec.meta["import"]["conversions"]
    r = cli("import", plain, "-o", tmp_path / "qst")
    assert r.returncode == 0, r.stderr
    assert len(FlightRecord.read(tmp_path / "qst.csv")) == 3001


def _asc_lines(n=60, names=None, units=None):
    """A small synthetic ATTAS text file: a level flight at 5 deg alpha (degrees, .mat units)."""
    from flightid.importers.attas_text import ATTAS_COLUMNS, MAT_UNITS

    m = np.zeros((n, len(ATTAS_COLUMNS)))
    col = {c: i for i, c in enumerate(ATTAS_COLUMNS)}
    m[:, col["T"]] = 0.04 * np.arange(n)
    m[:, col["VTASCG"]], m[:, col["RHO"]], m[:, col["AZCG"]] = 90.0, 0.74, -9.81
    m[:, col["ALCG"]] = m[:, col["THE"]] = 5.0
    m[:, col["HQNH"]] = 5000.0
    head = []
    if names is not None or units is not None:
        names = names or list(ATTAS_COLUMNS)
        units = units or [u.upper().replace("^", "") for u in MAT_UNITS]
        head = ["Data file: synthetic", "44 Variables plus time", "", " ".join(names), " ".join(units)]
    return head + [" ".join(f"{v:.7e}" for v in row) for row in m]


def test_attas_text_header_checked_and_errors(tmp_path, cli):
    from flightid.importers.attas_text import ATTAS_COLUMNS, MAT_UNITS

    path = tmp_path / "s.asc"
    path.write_text("\n".join(_asc_lines()))
    (rec,) = import_file(path)
    assert rec["h"][0] == pytest.approx(5000.0) and rec["alpha"][0] == pytest.approx(np.radians(5.0))
    units = [u.upper().replace("^", "") for u in MAT_UNITS]  # HQNH in FT, PSTAT in HPA as in the .mat files
    path.write_text("\n".join(_asc_lines(units=units)))
    (rec,) = import_file(path)
    assert rec["h"][0] == pytest.approx(5000.0 * 0.3048)
    names = list(ATTAS_COLUMNS)
    names[12], names[13] = names[13], names[12]
    path.write_text("\n".join(_asc_lines(names=names)))
    with pytest.raises(FlightIDError, match="header column 13 is 'BECG', expected 'ALCG'"):
        import_file(path)
    bad = list(units)
    bad[14] = "DEG"
    path.write_text("\n".join(_asc_lines(units=bad)))
    with pytest.raises(FlightIDError, match=r"column 15 \(VTASCG\) has the unit 'DEG', expected a speed"):
        import_file(path)
    lines = _asc_lines()
    lines[7] = lines[7].rsplit(" ", 1)[0]
    path.write_text("\n".join(lines))
    r = cli("import", path, "-o", tmp_path / "out")
    assert r.returncode == 2 and "a data line has 44 columns, expected 45" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    path.write_text("Data file: x\nno numbers here\n")
    r = cli("import", path, "-o", tmp_path / "out")
    assert r.returncode == 2 and "no line of numbers" in r.stderr
