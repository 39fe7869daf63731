"""Shared fixtures: flightid's own case-5 record and records from the independent simulator
(``tests/independent_sim.py``), and a helper to run the CLI in a subprocess."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

import independent_sim  # noqa: E402

REPO = Path(__file__).resolve().parents[1]

#: Aileron 3-2-1-1 then, overlapping its end, a rudder 2-1-1-2: distinguishable inputs.
AILERON = independent_sim.multistep((3, -2, 1, -1), 0.6, 0.03, 1.0, 0.1)
RUDDER = independent_sim.multistep((2, -1, -1, 2), 0.7, 0.03, 5.5, 0.1)
ACCEL_POSITION = [3.0, 0.4, -0.8]
MOMENT_REFERENCE = [0.6, 0.0, -0.3]


def independent_inputs(t):
    return AILERON(t), RUDDER(t)


def run_cli(*args, cwd=None, timeout=120):
    """``python -m flightid.cli ARGS`` in a subprocess; returns the CompletedProcess."""
    env = dict(os.environ)
    env.pop("FLIGHTID_DEBUG", None)
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    return subprocess.run([sys.executable, "-m", "flightid.cli", *map(str, args)], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="session")
def cli():
    return run_cli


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
def independent_files(independent_record, tmp_path_factory):
    """The independent record written as a contract record (plain pandas/json): its stem."""
    stem = tmp_path_factory.mktemp("independent") / "testjet"
    independent_sim.write_record(independent_record, stem)
    return stem
