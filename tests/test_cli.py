"""The command line, run in this interpreter (``flightid.cli.main``): one-line errors with exit
code 2, --help, --force (also when two writers race), folder outputs, untouched inputs,
warnings; and one smoke test of the installed console script."""

from __future__ import annotations

import hashlib
import json
import os
import threading

import numpy as np
import pandas as pd
import pytest

from conftest import run_console_script

COMMANDS = ("simulate", "import", "reconstruct", "estimate", "compare", "run", "campaign", "campaign-report", "demo")


def sha(path) -> str:
    return hashlib.sha256(open(path, "rb").read()).hexdigest()


@pytest.fixture(scope="module")
def case5_files(cli, tmp_path_factory):
    """`flightid simulate --model lateral --case 5 -o case5`: (folder, data, sidecar)."""
    folder = tmp_path_factory.mktemp("cli")
    res = cli("simulate", "--model", "lateral", "--case", "5", "-o", "case5", cwd=folder)
    assert res.returncode == 0, res.stderr
    assert "wrote" in res.stdout and "501 samples" in res.stdout
    return folder, pd.read_csv(folder / "case5.csv"), json.loads((folder / "case5.json").read_text())


def bad_record(folder, name, data, meta):
    data.to_csv(folder / f"{name}.csv", index=False)
    (folder / f"{name}.json").write_text(meta if isinstance(meta, str) else json.dumps(meta))
    return f"{name}.csv"


def assert_one_line_error(res, *words):
    assert res.returncode == 2, (res.returncode, res.stdout, res.stderr)
    err = res.stderr.strip()
    assert "Traceback" not in res.stderr and "Traceback" not in res.stdout
    assert len(err.splitlines()) == 1, err
    assert err.startswith("flightid: error: "), err
    for w in words:
        assert w in err, (w, err)
    return err


def test_beta_in_degrees(cli, case5_files):
    folder, data, meta = case5_files
    d = data.copy()
    d["beta"] = np.degrees(d["beta"])
    name = bad_record(folder, "beta_deg", d, meta)
    res = cli("estimate", name, "-o", "e_beta.json", cwd=folder)
    assert_one_line_error(res, "'beta'", "degrees")
    assert not (folder / "e_beta.json").exists()


def test_p_in_degrees_per_second_through_simulate_output(cli, case5_files):
    folder, data, meta = case5_files
    d = data.copy()
    d["p"] = np.degrees(d["p"])
    res = cli("estimate", bad_record(folder, "p_deg", d, meta), "-o", "e_p.json", cwd=folder)
    assert_one_line_error(res, "'p'", "rad/s", "degrees")


def test_nan_rows(cli, case5_files):
    folder, data, meta = case5_files
    d = data.copy()
    d.loc[100:104, "r"] = np.nan
    res = cli("estimate", bad_record(folder, "nan_rows", d, meta), "-o", "e_nan.json", cwd=folder)
    err = assert_one_line_error(res, "NaN", "rows 101-105")
    assert err.endswith("of channel(s) r"), err


def test_no_ay(cli, case5_files):
    folder, data, meta = case5_files
    res = cli("estimate", bad_record(folder, "no_ay", data.drop(columns=["ay"]), meta), "-o", "e_ay.json",
              cwd=folder)
    assert_one_line_error(res, "'ay'", "missing")


def test_sidecar_problems(cli, case5_files):
    folder, data, meta = case5_files
    data.to_csv(folder / "lonely.csv", index=False)
    assert_one_line_error(cli("estimate", "lonely.csv", "-o", "e1.json", cwd=folder), "sidecar missing", "lonely.json")
    name = bad_record(folder, "broken", data, '{"aircraft": {"name": "ATTAS",}')
    assert_one_line_error(cli("estimate", name, "-o", "e2.json", cwd=folder), "malformed sidecar", "broken.json")
    name = bad_record(folder, "stranger", data, {"aircraft": {"name": "Dornier 228"}})
    assert_one_line_error(cli("estimate", name, "-o", "e3.json", cwd=folder), "unknown aircraft 'Dornier 228'")


def test_force_inputs_untouched_and_no_temporary_files(cli, case5_files, tmp_path):
    folder, data, meta = case5_files
    src = tmp_path / "rec"
    data.to_csv(f"{src}.csv", index=False)
    (tmp_path / "rec.json").write_text(json.dumps(meta))
    before = sha(f"{src}.csv"), sha(f"{src}.json")
    assert cli("estimate", "rec.csv", "-o", "e.json", cwd=tmp_path).returncode == 0
    first = sha(tmp_path / "e.json")
    err = assert_one_line_error(cli("estimate", "rec.csv", "-o", "e.json", "--method", "ls", cwd=tmp_path),
                                "exists", "--force")
    assert "e.json" in err
    assert sha(tmp_path / "e.json") == first
    assert cli("estimate", "rec.csv", "-o", "e.json", "--force", cwd=tmp_path).returncode == 0
    assert (sha(f"{src}.csv"), sha(f"{src}.json")) == before  # inputs never modified
    assert sorted(os.listdir(tmp_path)) == ["e.json", "rec.csv", "rec.json"]  # no temporary files
    # simulate refuses too, and leaves the existing pair alone
    res = cli("simulate", "--model", "lateral", "--case", "1", "-o", "rec", cwd=tmp_path)
    assert_one_line_error(res, "exists", "--force")
    assert (sha(f"{src}.csv"), sha(f"{src}.json")) == before
    res = cli("simulate", "--model", "lateral", "--case", "1", "-o", "rec", "--force", cwd=tmp_path)
    assert res.returncode == 0 and sha(f"{src}.csv") != before[0]
    assert sorted(os.listdir(tmp_path)) == ["e.json", "rec.csv", "rec.json"]


def test_bad_requests(cli, case5_files):
    folder, _, _ = case5_files
    assert_one_line_error(cli("simulate", "--model", "lateral", "--case", "9", "-o", "c9", cwd=folder),
                          "unknown manoeuvre preset")
    assert_one_line_error(cli("estimate", "case5.csv", "--neurons", "4", "-o", "x.json", cwd=folder),
                          "--neurons", "does not apply to --method ls")
    assert_one_line_error(cli("estimate", "nothing.csv", "-o", "x.json", cwd=folder), "not found")
    # a usage error and an unknown method: one line each, naming what is wrong and where to look
    assert_one_line_error(cli("estimate", cwd=folder), "required: records", "flightid estimate --help")
    assert_one_line_error(cli("estimate", "case5.csv", "--method", "lss", "-o", "x.json", cwd=folder),
                          "unknown method 'lss' (known: ls, oem")
    assert_one_line_error(cli("estimate", "case5.csv", "--bogus", "-o", "x.json", cwd=folder),
                          "unrecognised arguments: --bogus")
    assert not (folder / "x.json").exists()


def test_help_on_every_command(cli):
    res = cli("--help")
    assert res.returncode == 0 and "usage: flightid" in res.stdout
    for cmd in COMMANDS:
        assert cmd in res.stdout
        one = cli(cmd, "--help")  # each --help exits 0 after printing its usage
        assert one.returncode == 0 and f"usage: flightid {cmd}" in one.stdout, (cmd, one)
    assert "--method" in cli("estimate", "--help").stdout
    assert "equivalent airspeed (EAS)" in cli("simulate", "--help").stdout
    res = cli("--version")
    assert res.returncode == 0 and res.stdout.startswith("flightid ")


def test_console_script_smoke(tmp_path):
    """The installed entry point (one interpreter): a bad request exits 2 with one line."""
    res = run_console_script("estimate", "nothing.csv", "-o", "x.json", cwd=tmp_path)
    assert_one_line_error(res, "record file not found", "nothing.csv")
    assert os.listdir(tmp_path) == []


def test_two_concurrent_writers_one_wins(case5_files, tmp_path, monkeypatch, capsys):
    """Two `estimate` runs to one output at once: both pass the early 'exists?' check (they
    wait for each other just before writing), exactly one writes, the other says 'exists'."""
    import flightid.records.types as records  # Estimate.write calls its atomic_write
    from flightid.cli import main

    folder, data, meta = case5_files
    bad_record(tmp_path, "rec", data, meta)
    real_write, gate = records.atomic_write, threading.Barrier(2, timeout=60)

    def racing_write(files, force=True):
        gate.wait()  # both writers are past their checks and about to write
        return real_write(files, force=force)

    monkeypatch.setattr(records, "atomic_write", racing_write)
    monkeypatch.delenv("FLIGHTID_DEBUG", raising=False)
    codes = []
    args = ["estimate", str(tmp_path / "rec.csv"), "-o", str(tmp_path / "e.json")]
    threads = [threading.Thread(target=lambda: codes.append(main(args))) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(120)
    assert sorted(codes) == [0, 2], codes
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"flightid: error: output {tmp_path / 'e.json'} exists; use --force to replace it"], err
    assert json.loads((tmp_path / "e.json").read_text())["method"] == "ls"
    assert sorted(os.listdir(tmp_path)) == ["e.json", "rec.csv", "rec.json"]  # no temporary files


def test_folder_where_a_file_goes(cli, case5_files, tmp_path):
    folder, data, meta = case5_files
    bad_record(tmp_path, "rec", data, meta)
    (tmp_path / "out.json").mkdir()
    (tmp_path / "st.csv").mkdir()
    for force in ((), ("--force",)):
        res = cli("estimate", "rec.csv", "-o", "out.json", *force, cwd=tmp_path)
        assert_one_line_error(res, "output out.json is a folder")
        res = cli("simulate", "--model", "lateral", "--case", "1", "-o", "st", *force, cwd=tmp_path)
        assert_one_line_error(res, "output st.csv is a folder")
        res = cli("compare", "out.json", "-o", "rec.csv", *force, cwd=tmp_path)
        assert res.returncode == 2 and "Traceback" not in res.stderr and len(res.stderr.splitlines()) == 1, res
    assert_one_line_error(cli("estimate", "rec.csv", "-o", "rec.csv/e.json", cwd=tmp_path),
                          "cannot write rec.csv/e.json: rec.csv is a file, not a folder")
    assert_one_line_error(cli("simulate", "--model", "lateral", "--case", "1", "-o", "rec.csv/sub/x", cwd=tmp_path),
                          "cannot write rec.csv/sub: rec.csv is a file, not a folder")
    assert sorted(os.listdir(tmp_path)) == ["out.json", "rec.csv", "rec.json", "st.csv"]


def test_file_system_refusals_are_one_line(cli, monkeypatch, tmp_path):
    """An OSError from below (here: the disk is full) is bad luck, not a bug: exit 2, one line."""
    import flightid.records.files as records

    def full(*args, **kwargs):
        raise OSError(28, "No space left on device", str(tmp_path / "x.csv"))

    monkeypatch.setattr(records.tempfile, "mkstemp", full)
    res = cli("simulate", "--model", "lateral", "--case", "1", "-o", "x", cwd=tmp_path)
    assert_one_line_error(res, "cannot write x.csv: No space left on device")  # the output, as given


def test_implausible_value_and_other_separator(cli, case5_files, tmp_path):
    folder, data, meta = case5_files
    d = data.copy()
    d.loc[40, "r"] = 1e30
    err = assert_one_line_error(cli("estimate", bad_record(tmp_path, "huge", d, meta), "-o", "e.json", cwd=tmp_path),
                                "'r'", "1e+30", "row 41", "implausible value")
    assert "degrees" not in err
    data.to_csv(tmp_path / "semi.csv", index=False, sep=";")
    (tmp_path / "semi.json").write_text(json.dumps(meta))
    assert_one_line_error(cli("estimate", "semi.csv", "-o", "e.json", cwd=tmp_path), "semi.csv", "separated by ';'")
    assert not (tmp_path / "e.json").exists()


def test_unknown_column_is_mentioned_once(cli, case5_files, tmp_path):
    folder, data, meta = case5_files
    d = data.assign(oat=15.0, Nz=1.0)
    res = cli("estimate", bad_record(tmp_path, "extra", d, meta), "-o", "e.json", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    lines = [ln for ln in res.stderr.splitlines() if "flightid: warning:" in ln]
    assert len(lines) == 1 and "'oat', 'Nz'" in lines[0] and "not in the contract" in lines[0], res.stderr


# slow: a 480 s JSBSim flight; test_jsbsim.py's test_a_drifting_flight_says_it_left_its_trim_and_
# withholds_the_truth_that_drifted checks the same flight's excursion and withheld truth, and
# test_unknown_column_is_mentioned_once a warning reaching the command line's stderr as one line
@pytest.mark.slow
def test_simulate_says_when_the_flight_drifted_from_its_trim(cli, tmp_path):
    """`simulate --model jsbsim --case 5 --duration 480`: the spiral and the withheld truth are
    two warning lines; the sidecar's truth holds only what stayed within the tolerance."""
    res = cli("simulate", "--model", "jsbsim", "--case", "5", "--duration", "480", "-o", "long", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 2, lines
    assert lines[0].startswith("flightid: warning: case5 left its trim condition: true airspeed changes by ")
    assert "altitude changes by 3809 m > 300 m" in lines[0]
    assert lines[1].startswith("flightid: warning: case5: no single true value of Cy_p, Cy_r, Cy_da, ")
    assert "more than 5 % over the record's 160.0-248.5 kn EAS" in lines[1]
    meta = json.loads((tmp_path / "long.json").read_text())
    assert "Cn_p" not in meta["truth"] and meta["truth_at_trim"]["Cn_p"] == -0.115
    assert meta["truth_spread"]["Cn_p"][1] == pytest.approx(-0.0501, abs=5e-4)
    assert meta["condition"]["speed_type"].startswith("equivalent airspeed")
    quiet = cli("simulate", "--model", "jsbsim", "--case", "5", "-o", "short", cwd=tmp_path)
    assert quiet.returncode == 0 and quiet.stderr == ""


def test_gitignore_covers_the_readme_outputs():
    """Every output of a ``flightid ... -o OUT`` line of the README and the guide (run from the
    top folder, as they say) is ignored by git: a tour leaves the working tree clean."""
    import subprocess
    from pathlib import Path

    top = Path(__file__).resolve().parents[1]
    if not (top / ".git").exists():
        pytest.skip("not a git checkout")
    stems, paths = ("simulate", "import", "reconstruct", "design-inputs"), []
    lines = [line for doc in ("README.md", "docs/guide.md") if (top / doc).exists()
             for line in (top / doc).read_text(encoding="utf-8").splitlines()]
    for line in lines:
        for part in line.split("#")[0].split("&&"):
            cmd = part.split()
            if cmd[:1] != ["flightid"] or len(cmd) < 2:
                continue
            out = cmd[cmd.index("-o") + 1] if "-o" in cmd else ("flightid-demo" if cmd[1] == "demo" else None)
            if out is None:
                continue
            if cmd[1] in stems:
                paths += [f"{out}.csv", f"{out}.json", f"{out}_1.csv"]
            elif out.endswith(".json"):
                paths += [out, out[:-5] + ".recursive.csv"]
            else:
                paths.append(f"{out}/report.md")
    assert len(paths) > 10, paths  # the tour is there to check
    got = subprocess.run(["git", "check-ignore", "--stdin"], input="\n".join(paths), capture_output=True, text=True,
                         cwd=top)
    assert set(got.stdout.split()) == set(paths), sorted(set(paths) - set(got.stdout.split()))
