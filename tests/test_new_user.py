"""What a new user hits first, each in-process: warnings through the ``warnings`` module,
the output folder judged before the work, a path given to ``fit``."""

from __future__ import annotations

import warnings

import pytest

from flightid.errors import FlightIDWarning
from flightid.estimators import make_estimator
from flightid.manoeuvres import preset
from flightid.simulation import simulate


@pytest.fixture(scope="module")
def short_case5():
    return simulate(preset("case5"), "lateral", noise_pct=1.0, seed=2, duration=8.0)


def test_fit_warnings_reach_a_script(short_case5):
    """A fit raises its result's warnings as FlightIDWarning, each once; the least-squares fit
    of its start values inside it raises none of its own."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        est = make_estimator("oem", max_iterations=2).fit(short_case5)
    raised = [str(w.message) for w in caught if issubclass(w.category, FlightIDWarning)]
    assert any("did not converge" in w for w in est.warnings)
    assert raised == est.warnings
    assert all(w.filename == __file__ for w in caught if issubclass(w.category, FlightIDWarning))


def test_a_fit_inside_a_fit_raises_none(short_case5):
    """Start values fitted inside another fit: only the outer result's warnings are raised."""
    from flightid.base import Estimator

    class Outer(Estimator):
        method = "outer"

        def fit(self, records):
            inner = make_estimator("oem", max_iterations=2).fit(records)  # alone, it warns
            inner.warnings = ["the outer fit's own warning"]
            return inner

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        Outer().fit(short_case5)
    assert [str(w.message) for w in caught if issubclass(w.category, FlightIDWarning)] == [
        "the outer fit's own warning"]


def test_cli_prints_each_warning_once(cli, short_case5, tmp_path):
    csv, _ = short_case5.write(tmp_path / "c5")
    res = cli("estimate", csv, "--method", "oem", "--max-iterations", "2", "-o", tmp_path / "e.json")
    assert res.returncode == 0, res.stderr
    lines = res.stderr.strip().splitlines()
    assert lines and all(line.startswith("flightid: warning: ") for line in lines)
    assert len(lines) == len(set(lines)) and any("did not converge" in line for line in lines)


def test_fit_takes_a_path_or_says_what_it_takes(short_case5, tmp_path):
    csv, _ = short_case5.write(tmp_path / "c5")
    from flightid.records import FlightRecord

    read = FlightRecord.read(csv)
    by_record, both = make_estimator("ls").fit(read), make_estimator("ls").fit([read, short_case5])
    for given, expected in ((str(csv), by_record), (csv, by_record), ([str(csv)], by_record),
                            ([csv, short_case5], both)):
        assert make_estimator("ls").fit(given).values() == expected.values(), given
    from flightid.errors import FlightIDError

    with pytest.raises(FlightIDError, match=r"^ls takes a FlightRecord, the path of a record \(STEM.csv\) or a list "
                                            r"of them; got int$"):
        make_estimator("ls").fit(5)
    with pytest.raises(FlightIDError, match="record file not found"):
        make_estimator("ls").fit(str(tmp_path / "nothing.csv"))
    with pytest.raises(FlightIDError, match="reconstruction takes a FlightRecord"):
        from flightid.reconstruction import FlightPathReconstruction

        FlightPathReconstruction().fit({"t": [0, 1]})


def test_simulate_says_where_sensor_errors_are():
    """simulate() flies the true motion; an option it does not take is one line, and sensor
    errors point to the layer above (flightid.sensors.apply_sensors), as `flightid simulate
    --sensors` applies them."""
    from flightid.errors import FlightIDError

    with pytest.raises(FlightIDError, match=r"^simulate \(lateral\): unknown option 'sensors': sensor errors "
                                            r"are flightid\.sensors\.apply_sensors\(record"):
        simulate(preset("case5"), "lateral", sensors="default")
    with pytest.raises(FlightIDError, match=r"unknown option 'noise' \(known: .*noise_pct"):
        simulate(preset("case5"), "jsbsim", noise=2.0)


@pytest.fixture
def read_only(tmp_path):
    """A folder this process cannot write into (root ignores permission bits: then /sys)."""
    import os
    from pathlib import Path

    if os.geteuid() != 0:
        folder = tmp_path / "read-only"
        folder.mkdir()
        folder.chmod(0o555)
        yield folder
        folder.chmod(0o755)
        return
    folder = Path("/sys")
    try:
        os.close(os.open(folder / ".flightid-test", os.O_CREAT | os.O_WRONLY, 0o600))
    except OSError:
        yield folder
        return
    os.unlink(folder / ".flightid-test")
    pytest.skip("no read-only folder to test with")


def test_demo_into_a_read_only_folder_fails_before_any_work(cli, read_only, monkeypatch):
    import importlib

    run = importlib.import_module("flightid.runs.run")  # the module (flightid.runs.run is also a function)

    def no_work(*args, **kwargs):
        raise AssertionError("the work started before the output folder was judged")

    monkeypatch.setattr(run, "reduction_records", no_work)
    res = cli("demo", "-o", read_only / "demo")
    assert res.returncode == 2 and res.stderr.count("\n") == 1, res.stderr
    assert res.stderr.startswith(f"flightid: error: cannot write into {read_only / 'demo'}")


def test_estimate_into_a_read_only_folder_names_it(cli, short_case5, tmp_path, read_only):
    csv, _ = short_case5.write(tmp_path / "c5")
    res = cli("estimate", csv, "-o", read_only / "e.json")
    assert res.returncode == 2 and res.stderr.count("\n") == 1, res.stderr
    assert f"cannot write into {read_only}" in res.stderr and ".tmp" not in res.stderr


def test_a_write_that_fails_later_names_the_output_not_its_temporary_file(monkeypatch, tmp_path):
    """The folder was writable when judged; the disk fills up before the write."""
    import flightid.records.files as records
    from flightid.errors import FlightIDError

    def full(*args, prefix="", dir=None, **kwargs):
        raise OSError(28, "No space left on device", f"{dir}/{prefix}abc.tmp")

    monkeypatch.setattr(records.tempfile, "mkstemp", full)
    with pytest.raises(FlightIDError, match=rf"^cannot write {tmp_path / 'e.json'}: No space left on device$"):
        records.atomic_write({tmp_path / "e.json": "{}"})
    assert list(tmp_path.iterdir()) == []


def test_campaign_into_a_read_only_folder_fails_before_its_banner(cli, read_only, tmp_path):
    """One line, exit 2, nothing printed before it and no cluster started; and an output that
    holds results is refused the same way without --resume or --force."""
    from pathlib import Path

    from flightid.campaign.runner import RESULTS_CSV

    config = Path(__file__).resolve().parents[1] / "tools" / "campaign_small.toml"
    res = cli("campaign", config, "-o", read_only / "camp")
    assert res.returncode == 2 and res.stdout == "" and res.stderr.count("\n") == 1, (res.stdout, res.stderr)
    assert res.stderr.startswith(f"flightid: error: cannot write into {read_only / 'camp'}")
    (tmp_path / "done").mkdir()
    (tmp_path / "done" / RESULTS_CSV).write_text("run_id\n")
    res = cli("campaign", config, "-o", tmp_path / "done")
    assert res.returncode == 2 and res.stdout == "" and "use --resume to continue it or --force" in res.stderr


def test_a_foreign_file_given_as_a_record_names_the_import(cli, tmp_path):
    """A .mat or .asc given where a record is expected: one line naming `flightid import`, not
    a missing NAME.mat.csv."""
    for name in ("flight.mat", "flight.asc"):
        (tmp_path / name).write_bytes(b"not read")
        res = cli("estimate", tmp_path / name, "--method", "ls", "-o", tmp_path / "e.json")
        assert res.returncode == 2 and res.stdout == "", res
        lines = res.stderr.strip().splitlines()
        assert len(lines) == 1 and "is not a contract record" in lines[0], lines
        assert f"flightid import {tmp_path / name} -o STEM" in lines[0] and ".csv.csv" not in lines[0]
    assert not (tmp_path / "e.json").exists()


def test_an_oem_estimate_imports_no_heavy_module_it_does_not_use(short_case5, tmp_path):
    """The process of `flightid estimate --method oem` (a fresh interpreter): scipy.stats,
    scipy.optimize, matplotlib, the networks and the stall model stay unimported: each costs
    import time on every command that does not need it."""
    import subprocess
    import sys

    csv, _ = short_case5.write(tmp_path / "c5")
    heavy = ("scipy.stats", "scipy.optimize", "matplotlib", "flightid.estimators.network", "flightid.models.kirchhoff")
    code = ("import sys; from flightid.cli import main; "
            f"rc = main(['estimate', {str(csv)!r}, '--method', 'oem', '--max-iterations', '2', '-o', "
            f"{str(tmp_path / 'e.json')!r}]); print(rc, [m for m in {heavy!r} if m in sys.modules])")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert res.stdout.strip().splitlines()[-1] == "0 []", (res.stdout, res.stderr)


def test_the_program_ends_with_mains_code_and_its_whole_output(short_case5, tmp_path):
    """`flightid` (cli.command, the console script) ends the process without the interpreter's
    teardown: its exit code is main's, and what it printed reaches a pipe whole (flushed first)."""
    import subprocess
    import sys

    import os

    csv, _ = short_case5.write(tmp_path / "c5")
    env = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}  # a pipe buffers, as a user's does
    run = lambda *args: subprocess.run([sys.executable, "-c", "import sys; sys.argv[0] = 'flightid'; "
                                        "from flightid.cli import command; command()", *args],
                                       capture_output=True, text=True, timeout=120, env=env)
    ok = run("estimate", str(csv), "--method", "ls", "-o", str(tmp_path / "e.json"))
    assert ok.returncode == 0 and ok.stdout.rstrip().splitlines()[-1] == f"wrote {tmp_path / 'e.json'}", ok
    assert (tmp_path / "e.json").exists()
    bad = run("estimate", str(tmp_path / "none.csv"), "--method", "ls", "-o", str(tmp_path / "f.json"))
    assert bad.returncode == 2 and bad.stderr.strip().splitlines() == [
        f"flightid: error: record file not found: {tmp_path / 'none.csv'}"], bad
