"""tools/ as a client of the package: every script imports flightid as a user's script would
(no sys.path edits, nothing from tests/), answers ``--help`` and runs its smallest case.

The scripts run in this interpreter (``runpy``), with tools/ first on the import path as
``python tools/NAME.py`` puts it (the scripts share two helper modules there); their smallest
cases that start a Dask cluster, fly JSBSim for long or read the real ATTAS records are slow.
"""

from __future__ import annotations

import re
import runpy
from pathlib import Path

import pytest

TOOLS = Path(__file__).resolve().parents[1] / "tools"
ATTAS = TOOLS.parents[1] / "shared" / "reference" / "attas"
#: Modules the scripts import, not scripts.
HELPERS = ("campaign_runs.py", "local_slopes.py", "tables_out.py")
SCRIPTS = sorted(p.name for p in TOOLS.glob("*.py") if p.name not in HELPERS)

#: script -> the arguments of its smallest case ({tmp}: a fresh folder), and whether it is slow.
SMALLEST = {
    "attas_disagreement.py": (["--smoke", "-o", "{tmp}"], True),
    "bench_delta.py": (["--smoke"], False),
    "bench_fdee.py": (["--smoke"], False),
    "bench_fem.py": (["--smoke"], True),
    "bench_oem.py": (["--smoke"], True),
    "bench_sensitivities.py": (["--smoke"], True),
    "bench_simulate.py": (["--smoke"], False),
    "campaign_checks.py": (["--smoke", "-o", "{tmp}"], True),
    "defaults_matrix.py": (["--smoke", "-o", "{tmp}"], True),
    "delay_rule_study.py": (["--smoke", "-o", "{tmp}"], True),
    "export_sweep.py": (["--smoke", "-o", "{tmp}"], True),
    "longitudinal_estimators.py": (["--smoke"], True),
    "local_derivatives.py": (["--smoke"], True),
    "make_attas_xml.py": (["--smoke"], False),
    "montecarlo_fem.py": (["--smoke"], True),
    "montecarlo_longitudinal.py": (["--smoke"], True),
    "montecarlo_oem.py": (["--smoke"], True),
    "montecarlo_reconstruction.py": (["--smoke"], True),
    "multisine_table.py": (["--smoke"], True),
    "output_information.py": (["--smoke", "-o", "{tmp}"], True),
    "reconstruct_attas.py": (["--smoke"], True),
    "repeatability.py": (["--smoke"], True),
    "unit_check_margins.py": (["--smoke"], False),
    "reproduce_paper.py": (["--smoke"], True),
    "stall_second_flight.py": (["--smoke"], True),
    "stall_fem.py": (["--smoke"], True),
    "stall_stabiliser.py": (["--smoke"], True),
    "stall_study.py": (["--smoke"], True),
    "validation_segments.py": (["--smoke"], False),
    "round_trip.py": (["--smoke"], False),
    "stepwise_study.py": (["--smoke", "-o", "{tmp}"], True),
    "mof_study.py": (["--smoke", "-o", "{tmp}"], True),
    "std_diagnosis.py": (["--smoke", "-o", "{tmp}"], False),
    "oem_real_stds.py": (["--smoke", "-o", "{tmp}"], True),
    "std_candidates.py": (["--smoke", "-o", "{tmp}"], True),
}
NEEDS_ATTAS = ("attas_disagreement.py", "reconstruct_attas.py")


def script_main(name: str, monkeypatch):
    monkeypatch.syspath_prepend(str(TOOLS))
    return runpy.run_path(str(TOOLS / name), run_name=f"tool_{name[:-3]}")["main"]


def test_every_script_has_a_smallest_case():
    assert not set(SCRIPTS) - set(SMALLEST), "a script in tools/ without its smallest case in SMALLEST"
    assert all("--smoke" in args for args, _ in SMALLEST.values()), "every script's smallest case is its --smoke"


@pytest.mark.parametrize("name", SCRIPTS)
def test_a_monte_carlo_loop_runs_through_campaign_or_says_why_not(name):
    """README, "Tools": a study over seeds runs through flightid.campaign, or its docstring says why not."""
    source = (TOOLS / name).read_text()
    if re.search(r"--seeds|--runs|--pairs", source):
        assert "flightid.campaign" in source or "flightid import campaign" in source, name


@pytest.mark.parametrize("name", SCRIPTS + list(HELPERS))
def test_imports_like_a_user_script(name):
    source = (TOOLS / name).read_text()
    assert "sys.path" not in source and "PYTHONPATH" not in source
    assert not re.search(r"^\s*(from|import)\s+(tests\b|test_\w+|conftest)", source, re.M)
    assert "tests/" not in source  # neither imported nor read from the test suite


@pytest.mark.parametrize("name", SCRIPTS)
def test_help(name, monkeypatch, capsys):
    main = script_main(name, monkeypatch)
    with pytest.raises(SystemExit) as stop:
        main(["--help"])
    assert stop.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith("usage:") and SMALLEST.get(name, (["--smoke"],))[0][0] in out


def _smallest(name, monkeypatch, tmp_path, capsys):
    if name in NEEDS_ATTAS and not ATTAS.exists():
        pytest.skip(f"the ATTAS records are not at {ATTAS}")
    args = [a.format(tmp=tmp_path / "out") for a in SMALLEST[name][0]]
    result = script_main(name, monkeypatch)(args)
    assert result in (None, 0) or isinstance(result, dict)  # bench_fdee returns its figures
    assert capsys.readouterr().out.strip()  # it reported something


@pytest.mark.parametrize("name", [n for n in SCRIPTS if not SMALLEST.get(n, (None, True))[1]])
def test_smallest_case(name, monkeypatch, tmp_path, capsys):
    _smallest(name, monkeypatch, tmp_path, capsys)


@pytest.mark.slow
@pytest.mark.parametrize("name", [n for n in SCRIPTS if SMALLEST.get(n, (None, True))[1]])
def test_smallest_case_slow(name, monkeypatch, tmp_path, capsys):
    _smallest(name, monkeypatch, tmp_path, capsys)
