#!/usr/bin/env python3
"""The export study (docs/studies/export.md): the round trip of JSBSim ATTAS's own derivatives,
the time of an export, and a scheduled database from a sweep of speeds flown at a speed between.

    python tools/export_sweep.py -o export-study            # the study's tables (markdown on stdout)
    python tools/export_sweep.py --smoke -o DIR              (two speeds, the round trip at 125 Hz only)

1. Round trip: the true derivatives of the JSBSim ATTAS at 160 kn (``truth_derivatives``) as a
   lateral and a longitudinal estimate, exported into one model, flown on the surfaces of the
   JSBSim records they describe (the paper's case 5, an elevator 3-2-1-1; ``replay``, linear
   between samples): per channel the largest difference over the channel's excursion, at a
   record rate equal to the integration rate (125 Hz: the replayed surfaces are the flown ones)
   and at 25 Hz (the replay's interpolation between samples adds its share).
2. Export time: the least of five exports of the two estimates (the package loaded).
3. Sweep: at each speed of ``--speeds`` the two records (25 Hz, ``--noise-pct`` measurement
   noise) estimated by ``--method``, every estimate exported into one model scheduled on
   equivalent airspeed; its tables at ``--between`` (JSBSim's lookup: linear, held outside)
   against the truth there; then both manoeuvres flown at ``--between`` by the true ATTAS
   (125 Hz records) and the exported model on their surfaces: the proof of match
   (``flightid.report.proof.proof_of_match``, Part 60 tests) and the largest difference per
   channel over its excursion.

Not a campaign (flightid.campaign): a handful of deterministic flights and one export, whose
tables are the derivatives and channels themselves, not statistics over seeds.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

import flightid
from flightid.estimators import make_estimator
from flightid.manoeuvres import preset, replay
from flightid.records import LATERAL_PARAMETERS, LONGITUDINAL_PARAMETERS, Estimate
from flightid.report.proof import proof_of_match
from flightid.simulation.jsbsim import simulate_jsbsim, truth_derivatives

#: The manoeuvres of every condition: lateral (aileron, then rudder) and longitudinal.
MANOEUVRES = {"lateral": ("case5", None), "longitudinal": ("elv3211", 15.0)}
AXIS_PARAMETERS = {"lateral": LATERAL_PARAMETERS, "longitudinal": LONGITUDINAL_PARAMETERS}
CHANNELS = ("V", "alpha", "beta", "p", "q", "r", "phi", "theta", "ax", "ay", "az", "h")


def fly(speed_kts: float, rate_hz: float, noise_pct: float = 0.0, seed: int = 0) -> dict:
    """The two records of one condition (JSBSim ATTAS, 125 Hz integration)."""
    return {axis: simulate_jsbsim(preset(man), speed_kts, rate_hz=rate_hz, integration_hz=125.0, duration=dur,
                                  noise_pct=noise_pct, seed=seed)
            for axis, (man, dur) in MANOEUVRES.items()}


def truth_estimates(records: dict, speed_kts: float) -> list[Estimate]:
    t = truth_derivatives(speed_kts)
    return [Estimate("truth", {k: {"value": t[k], "std": None} for k in AXIS_PARAMETERS[axis]}, rec.name)
            for axis, rec in records.items()]


#: The lateral-directional motion: not judged on a record without aileron or rudder input,
#: where its excursion is the integration's rounding alone.
LATERAL_CHANNELS = ("beta", "p", "r", "phi", "ay")


def differences(record, flown) -> dict:
    """{channel: largest |record - flown| over the record's excursion (max - min), %}."""
    lateral = np.ptp(record["da"]) > 0 or np.ptp(record["dr"]) > 0
    return {c: 100.0 * float(np.max(np.abs(record[c] - flown[c])) / np.ptp(record[c]))
            for c in CHANNELS if np.ptp(record[c]) > 0 and (lateral or c not in LATERAL_CHANNELS)}


def replayed(model, record, speed_kts: float, rate_hz: float):
    return simulate_jsbsim(replay(record), speed_kts, rate_hz=rate_hz, integration_hz=125.0, model=model.root)


def round_trip(out: Path, rates) -> list[str]:
    lines = ["| record | rate | " + " | ".join(CHANNELS) + " | worst |", "|---|---|" + "---|" * (len(CHANNELS) + 1)]
    for rate in rates:
        records = fly(160.0, rate)
        model = flightid.export(truth_estimates(records, 160.0), out / f"truth_{rate:g}Hz",
                                records=list(records.values()), force=True)
        for rec in records.values():
            d = differences(rec, replayed(model, rec, 160.0, rate))
            cells = [f"{d[c]:.3f}" if c in d else "-" for c in CHANNELS]
            lines.append(f"| {rec.name} | {rate:g} Hz | " + " | ".join(cells) + f" | **{max(d.values()):.3f}** |")
    return lines


def export_time(out: Path) -> str:
    records = fly(160.0, 25.0)
    ests = truth_estimates(records, 160.0)
    times = [flightid.export(ests, out / "timing", records=list(records.values()), force=True).timing_s
             for _ in range(5)]
    return f"export of two estimates (30 derivatives, one condition): least of 5 = {min(times) * 1000:.1f} ms, " \
           f"largest {max(times) * 1000:.1f} ms"


def sweep_model(out: Path, speeds, method: str, noise_pct: float):
    """Estimates by ``method`` at every speed, exported as one model."""
    estimates, records = [], []
    for k, kts in enumerate(speeds):
        for axis, rec in fly(kts, 25.0, noise_pct, seed=k).items():
            estimates.append(make_estimator(method, axis=axis).fit(rec))
            records.append(rec)
    return flightid.export(estimates, out / f"sweep_{method}", records=records, base="ATTAS", force=True), estimates


def derivative_table(model, estimates, speeds, between: float) -> list[str]:
    """Each derivative's estimate at every speed, the model at ``between``, the truth there."""
    at = truth_derivatives(between, model=model.root)
    truth = truth_derivatives(between)
    per_speed = {kts: {} for kts in speeds}
    for est, kts in zip(estimates, np.repeat(speeds, len(MANOEUVRES))):
        per_speed[kts].update({k: v["value"] for k, v in est.parameters.items()})
    head = " | ".join(f"{kts:g} kn" for kts in speeds)
    lines = [f"| derivative | {head} | model at {between:g} kn | truth at {between:g} kn | error | error % |",
             "|---|" + "---|" * (len(speeds) + 4)]
    for n in LATERAL_PARAMETERS + LONGITUDINAL_PARAMETERS:
        if n.endswith("_0"):
            continue
        cells = " | ".join(f"{per_speed[kts].get(n, float('nan')):.4f}" for kts in speeds)
        err = at[n] - truth[n]
        pct = f"{100 * err / abs(truth[n]):+.1f}" if abs(truth[n]) > 1e-6 else "-"
        lines.append(f"| {n} | {cells} | {at[n]:.4f} | {truth[n]:.4f} | {err:+.4f} | {pct} |")
    return lines


def flight_between(model, out: Path, between: float, figures: bool) -> list[str]:
    """Both manoeuvres at ``between`` by the true ATTAS and by the model: proof of match and
    the largest differences."""
    records = fly(between, 125.0)
    result = proof_of_match(model.root, list(records.values()), out / "proof" if figures else None,
                            force=True, figures=figures)
    lines = ["Proof of match (Part 60; margin 1 - error/tolerance):", ""]
    lines += [f"    {line}" for line in result.summary().splitlines()]
    lines += ["", "| record | " + " | ".join(CHANNELS) + " | worst |", "|---|" + "---|" * (len(CHANNELS) + 1)]
    for rec in records.values():
        d = differences(rec, replayed(model, rec, between, 125.0))
        lines.append(f"| {rec.name} | " + " | ".join(f"{d[c]:.2f}" if c in d else "-" for c in CHANNELS)
                     + f" | **{max(d.values()):.2f}** |")
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-o", "--output", default="export-study", help="folder for the models and the proof report")
    ap.add_argument("--speeds", default="140,160,200", help="equivalent airspeeds of the sweep, kn (default 140,160,200)")
    ap.add_argument("--between", type=float, default=180.0, help="the speed flown between them, kn (default 180)")
    ap.add_argument("--method", default="ls", help="estimator of the sweep (default ls)")
    ap.add_argument("--noise-pct", type=float, default=0.0, help="measurement noise of the sweep's records (%%)")
    ap.add_argument("--smoke", action="store_true", help="smallest case: speeds 160,200, round trip at 125 Hz only")
    a = ap.parse_args(argv)
    out = Path(a.output)
    speeds = [160.0, 200.0] if a.smoke else [float(s) for s in a.speeds.split(",")]
    started = time.perf_counter()
    print("## Round trip: JSBSim ATTAS's true derivatives exported and flown (max |difference| / excursion, %)\n")
    print("\n".join(round_trip(out, (125.0,) if a.smoke else (125.0, 25.0))))
    print(f"\n## Export time\n\n{export_time(out)}\n")
    model, estimates = sweep_model(out, speeds, a.method, a.noise_pct)
    print(f"## Sweep: {a.method} at {', '.join(f'{s:g}' for s in speeds)} kn, one model "
          f"(schedule {model.metadata['schedule']['property']}), noise {a.noise_pct:g} %\n")
    print("\n".join(derivative_table(model, estimates, speeds, a.between)))
    print(f"\n## The model flown at {a.between:g} kn against the true ATTAS\n")
    print("\n".join(flight_between(model, out, a.between, figures=not a.smoke)))
    print(f"\n(wall time {time.perf_counter() - started:.1f} s; models in {out})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
