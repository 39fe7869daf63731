"""Timing of the Delta-method networks (run it alone on an idle machine).

Paper mode: seconds per network for 200 and 1500 samples x 5000 epochs of sequential
back-propagation (numba), and the plain numpy reference of the tests timed over a few epochs in
the same run (per-epoch ratio); a whole paper-mode estimate of an 800-sample record including
the JIT compile in a fresh process. Refined mode: seconds per estimate of case 5 and case 7.

    python3 tools/bench_delta.py
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from flightid.estimators.network import initial_weights, train_sequential  # noqa: E402
from test_network import reference_sequential_backprop  # noqa: E402


def patterns(n, seed=0):
    rng = np.random.default_rng(seed)
    X = rng.uniform(-1, 1, (n, 5))
    y = 0.5 + 0.15 * np.tanh(X @ np.array([0.8, -0.5, 0.3, 0.2, -0.1]))
    return X, y


def time_numba(n, epochs=5000):
    X, y = patterns(n)
    W1, b1, W2, b2 = initial_weights(5, 6, 0)
    train_sequential(X, y, W1.copy(), b1.copy(), W2.copy(), b2, 0.3, 0.5, 0.85, 2, 0.0)  # JIT warm
    t0 = time.perf_counter()
    _, hist = train_sequential(X, y, W1, b1, W2, b2, 0.3, 0.5, 0.85, epochs, 0.0)
    assert len(hist) == epochs
    return time.perf_counter() - t0


def time_numpy(n, epochs=3):
    X, y = patterns(n)
    W1, b1, W2, b2 = initial_weights(5, 6, 0)
    t0 = time.perf_counter()
    reference_sequential_backprop(X, y, W1, b1, W2, b2, 0.3, 0.5, 0.85, epochs)
    return (time.perf_counter() - t0) / epochs


WHOLE = """
import time; t0 = time.perf_counter()
from flightid.manoeuvres import preset
from flightid.simulation.lateral import simulate_lateral
from flightid.estimators.delta_method import DeltaMethod
rec = simulate_lateral(preset('case5'), rate_hz=40.0)   # 801 samples
t1 = time.perf_counter()
est = DeltaMethod(mode='paper', tolerance=0.0).fit(rec)
print(len(rec), time.perf_counter() - t1, time.perf_counter() - t0)
"""


def main():
    print("paper mode, sequential back-propagation, 6 neurons, 5 inputs, 5000 epochs (tolerance 0)")
    print(f"{'samples':>8} {'numba s/network':>16} {'numpy s/epoch':>14} {'numpy s/network (extrap.)':>26} {'ratio':>8}")
    for n in (200, 1500):
        tn = time_numba(n)
        tp = time_numpy(n, epochs=3 if n == 200 else 1)
        print(f"{n:>8} {tn:>16.3f} {tp:>14.4f} {tp * 5000:>26.1f} {tp * 5000 / tn:>8.0f}")
    out = subprocess.run([sys.executable, "-c", WHOLE], capture_output=True, text=True, cwd=ROOT,
                         env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"})
    if out.returncode == 0:
        n, fit_s, total_s = out.stdout.split()
        print(f"whole paper-mode estimate, {n} samples, 3 networks x 5000 epochs: fit {float(fit_s):.2f} s, "
              f"process incl. imports and JIT {float(total_s):.2f} s")
    else:
        print("whole-estimate run failed:", out.stderr.strip().splitlines()[-1])

    from flightid.estimators.delta_method import DeltaMethod
    from flightid.manoeuvres import preset
    from flightid.simulation.lateral import simulate_lateral

    print("refined mode (8-member ensemble, 3 coefficients)")
    for case in ("case5", "case7"):
        rec = simulate_lateral(preset(case), seed=0)
        DeltaMethod(mode="refined", ensemble=1).fit(rec)
        t0 = time.perf_counter()
        est = DeltaMethod(mode="refined").fit(rec)
        its = {c: est.diagnostics["fit"][c]["iterations"] for c in ("Cy", "Cl", "Cn")}
        print(f"  {case} ({len(rec)} samples): {time.perf_counter() - t0:.2f} s; L-BFGS iterations {its}")


if __name__ == "__main__":
    main()
