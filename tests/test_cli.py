"""The command line through a subprocess: one-line errors with exit code 2, --help, --force,
untouched inputs, and the demo."""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from conftest import REPO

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
    assert_one_line_error(res, "NaN", "rows 101-105", "'r'" if "'r'" in res.stderr else "r")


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
                          "--neurons", "do not apply")
    assert_one_line_error(cli("estimate", "nothing.csv", "-o", "x.json", cwd=folder), "not found")
    res = cli("estimate", cwd=folder)  # argparse usage error: also exit 2, no traceback
    assert res.returncode == 2 and "Traceback" not in res.stderr and "usage" in res.stderr


def test_help_on_every_command(cli):
    res = cli("--help")
    assert res.returncode == 0 and "usage: flightid" in res.stdout
    for cmd in COMMANDS:
        assert cmd in res.stdout
    res = cli("estimate", "--help")
    assert res.returncode == 0 and "--method" in res.stdout
    # the other commands in one interpreter (each --help exits 0 after printing its usage)
    code = ("import sys, contextlib, io\nfrom flightid.cli import main\nbad = []\n"
            f"for cmd in {list(COMMANDS)!r}:\n"
            "    buf = io.StringIO()\n"
            "    try:\n"
            "        with contextlib.redirect_stdout(buf):\n"
            "            main([cmd, '--help'])\n"
            "        bad.append(cmd + ': no exit')\n"
            "    except SystemExit as e:\n"
            "        if e.code != 0 or ('usage: flightid ' + cmd) not in buf.getvalue():\n"
            "            bad.append(f'{cmd}: {e.code}')\n"
            "print(bad)\n")
    env = dict(os.environ, PYTHONPATH=str(REPO))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert out.returncode == 0 and out.stdout.strip() == "[]", (out.stdout, out.stderr)
    res = cli("--version")
    assert res.returncode == 0 and "flightid" in res.stdout


