"""Shared fixtures: flightid's own case-5 record and records from the independent simulator
(``flightid.simulation.independent.lateral``), and ``cli``: the command line run in this interpreter.

A test that calls a compiled function (``models.lateral.model_rates``, ``models.longitudinal.model_rates``)
from Python passes every argument, the array defaults too (``NO_HIDDEN``, ``NO_TERMS``): numba types an
omitted array default by the array itself, a type it cannot find in its cache in the next process, so it
would compile the function again in every test session."""

from __future__ import annotations

import ast
import contextlib
import io
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

#: One BLAS thread in every test process, set before numpy is first imported (OpenBLAS reads it once,
#: when it loads): the tests' matrices are small, on which the extra threads of a threaded BLAS spin
#: for work and take CPU from the tests beside them, two pytest-xdist workers each starting one per
#: core; the campaign's local workers run with the same setting (``campaign.runner.WORKER_ENV``).
#: A value the caller set stays.
for _variable in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")

import numpy as np  # noqa: E402 (after the thread setting above)
import pytest  # noqa: E402

from flightid.simulation.independent import lateral as independent_sim  # noqa: E402

REPO = Path(__file__).resolve().parents[1]

#: Aileron 3-2-1-1 then, overlapping its end, a rudder 2-1-1-2: distinguishable inputs.
AILERON = independent_sim.multistep((3, -2, 1, -1), 0.6, 0.03, 1.0, 0.1)
RUDDER = independent_sim.multistep((2, -1, -1, 2), 0.7, 0.03, 5.5, 0.1)
ACCEL_POSITION = [3.0, 0.4, -0.8]
MOMENT_REFERENCE = [0.6, 0.0, -0.3]


def central_differences(model, D, state, substeps: int, step: float) -> np.ndarray:
    """Central differences (n, outputs, D.size + states) of ``model.simulate`` by the derivative
    matrix ``D`` row by row, then by the initial ``state``, of relative ``step``."""
    cols = []
    for a, b in np.ndindex(D.shape):
        h = step * max(abs(D[a, b]), 0.05)
        Dp, Dm = D.copy(), D.copy()
        Dp[a, b] += h
        Dm[a, b] -= h
        cols.append((model.simulate(Dp, state, substeps) - model.simulate(Dm, state, substeps)) / (2 * h))
    for k in range(len(state)):
        h = step * max(abs(state[k]), 0.01)
        sp, sm = state.copy(), state.copy()
        sp[k] += h
        sm[k] -= h
        cols.append((model.simulate(D, sp, substeps) - model.simulate(D, sm, substeps)) / (2 * h))
    return np.stack(cols, axis=2)


def independent_inputs(t):
    return AILERON(t), RUDDER(t)


@dataclass
class CliResult:
    """What a run of the command line left: its exit code and what it printed."""

    returncode: int
    stdout: str
    stderr: str


def call_cli(*args, cwd=None, timeout=None) -> CliResult:
    """``flightid ARGS`` in this interpreter: ``flightid.cli.main`` with its output captured,
    run from ``cwd``; the exit code is main's return value or argparse's SystemExit code.
    (``timeout`` is accepted for the callers written for a subprocess; it is not enforced.)"""
    from flightid.cli import main

    out, err = io.StringIO(), io.StringIO()
    here, debug = os.getcwd(), os.environ.pop("FLIGHTID_DEBUG", None)
    try:
        if cwd is not None:
            os.chdir(cwd)
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                code = main([str(a) for a in args])
            except SystemExit as exc:  # argparse: --help, --version, usage errors
                code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    finally:
        os.chdir(here)
        if debug is not None:
            os.environ["FLIGHTID_DEBUG"] = debug
    return CliResult(code, out.getvalue(), err.getvalue())


def run_console_script(*args, cwd=None, timeout=120):
    """The installed ``flightid`` console script in a subprocess (the one smoke test of the
    entry point); returns the CompletedProcess."""
    env = dict(os.environ)
    env.pop("FLIGHTID_DEBUG", None)
    script = Path(sys.executable).parent / "flightid"
    command = [str(script)] if script.exists() else [sys.executable, "-m", "flightid.cli"]
    return subprocess.run([*command, *map(str, args)], cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=timeout)


@pytest.fixture(scope="session")
def cli():
    return call_cli


#: A valid 1 x 1 PNG: what ``no_pixels`` puts in a report in place of each figure's image.
TINY_PNG = bytes.fromhex("89504e470d0a1a0a0000000d49484452000000010000000108060000001f15c489"
                         "0000000b49444154789c6360000200000500017a5eab3f0000000049454e44ae426082")


@pytest.fixture
def no_pixels(monkeypatch):
    """Every report figure is built (its data, axes and labels) but not rasterised: ``png_bytes``
    returns :data:`TINY_PNG`. For end-to-end tests of what a run or a report writes and says;
    rasterising is most of a report's time, and the figure tests (test_report.py,
    test_report_longitudinal.py) draw theirs."""
    from flightid.campaign import report as campaign_report
    from flightid.report import figures

    monkeypatch.setattr(figures, "png_bytes", lambda fig, dpi=110: TINY_PNG)
    monkeypatch.setattr(campaign_report, "png_bytes", lambda fig, dpi=110: TINY_PNG)


@pytest.fixture(scope="session")
def case5_record():
    """flightid's 3-DOF ATTAS, case 5, noiseless."""
    from flightid.manoeuvres import preset
    from flightid.simulation.lateral import simulate_lateral

    return simulate_lateral(preset("case5"))


@pytest.fixture(scope="session")
def independent_record():
    """The independent simulator's TestJet: non-zero C_0's, accelerometer 3 m ahead of, 0.4 m
    right of and 0.8 m above the CG, derivatives about a moment reference 0.6 m ahead and 0.3 m
    above the CG, a prescribed pitch-rate oscillation; noiseless, pdot and rdot recorded."""
    return independent_sim.independent_record(
        independent_sim.default_aircraft(), independent_sim.default_derivatives(), independent_inputs,
        duration=15.0, dt=0.04, accel_position=ACCEL_POSITION, moment_reference=MOMENT_REFERENCE,
        pitch_rate_amplitude=0.01, name="testjet")


@pytest.fixture(scope="session")
def independent_longitudinal():
    """The independent longitudinal simulator's jet, its elevator 3-2-1-1, noiseless, the flow
    sensor 6 m ahead of and 0.3 m below the CG, the accelerometer 0.5 m ahead and 0.2 m below, the
    moment reference 0.15 m ahead: simulated once for the tests of several files (scipy's
    integrator is most of its time), which copy it (``add_noise``, ``copy``) before changing it."""
    from flightid.simulation.independent import longitudinal

    return longitudinal.independent_longitudinal_record(flow_position=(6.0, 0.0, 0.3), accel_position=(0.5, 0.0, 0.2),
                                                        moment_reference=(0.15, 0.0, 0.0))


@pytest.fixture(scope="session")
def independent_files(independent_record, tmp_path_factory):
    """The independent record written as a contract record (plain pandas/json): its stem."""
    stem = tmp_path_factory.mktemp("independent") / "testjet"
    independent_sim.write_record(independent_record, stem)
    return stem


PACKAGE = REPO / "flightid"


def statements(tree):
    """Every statement of a parsed module at any depth (a definition or an import is a
    statement, so this finds every one that ``ast.walk`` finds, without visiting expressions)."""
    for field in ("body", "orelse", "finalbody", "handlers", "cases"):
        for child in getattr(tree, field, None) or ():
            yield child
            yield from statements(child)


@pytest.fixture(scope="session")
def package_trees():
    """{path: parsed module} of every file of flightid/, parsed once for the structure tests
    (test_layers.py, test_sizes.py) when one of them runs, not at collection."""
    return {path: ast.parse(path.read_text(), str(path)) for path in sorted(PACKAGE.rglob("*.py"))}
