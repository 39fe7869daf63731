"""The stall study (docs/studies/stall.md): Kirchhoff's flow-separation model identified by
output error on a simulated stall with a known truth and on the ATTAS quasi-steady stall
fAttas_qst01, and the refined Delta method's local lift slope beside the model's.

    python3 tools/stall_study.py [--figure docs/figures/stall_lift_slope.png] [--smoke]

Records:
- simulated: the independent longitudinal simulator (flightid.simulation.independent, its own
  equations) with the stall (a1 25/rad, alpha* 0.20 rad, tau1 0.3 s, tau2 0.4 s, CD_sep 0.05,
  Cm_sep -0.06) flying a 3-2-1-1, a slow pull through the stall with another 3-2-1-1 and the
  release, 20 s at 25 Hz, 1 % noise on every output (seed 1);
- JSBSim: the ATTAS with its Kirchhoff stall switched on (``simulate_jsbsim(..., stall=True)``)
  flying the ``qstall`` preset from 160 kn, 45 s at 25 Hz, 1 % noise on every output (seed 1);
  for the speed, the same flight recorded for 120 s (3001 samples);
- fAttas_qst01.asc from ../shared/reference/attas (when present): 120 s, 3001 samples.

Printed: on the simulated records oem's 18 parameters (model "kirchhoff") against the truth
(z = error / std) and the fit per output; on fAttas_qst01 the record's kinematic checks (the
pitch gyro's bias, the stabiliser trim), oem with the coefficients as outputs (FVSysID test case
27's form: ``--outputs CL,CD,Cm``, both hystereses) with its fit per coefficient, and the flown
models (the whole record with the defaults; from 26 s, in 23.5-s segments with the pitch-rate
bias: linear, the stall with its separation's shape held at the coefficient form's, and all
free) with the fit per output (Theil's U, R^2); the seconds each fit took. The figure: the refined
Delta's local CL_alpha (its per-sample readout binned by alpha, +/- the bins' std) and stepwise
regression's dCL/dalpha (its chosen CL model along the record, binned alike, +/- the std of each
bin's mean) against the stall model's lift slope, quasi-steady (x at its static value) and with
x held (CL_alpha ((1 + sqrt(x))/2)^2 along the record).

``--smoke``: the simulated record at 10 s, oem only, no figure.
"""

from __future__ import annotations

import argparse
import time
import warnings
from pathlib import Path

import numpy as np

from flightid.estimators.delta_readout import LOCAL_BINS
from flightid.estimators.output_error import OutputError
from flightid.estimators.stepwise import derivative_along
from flightid.estimators.structure import structure
from flightid.models import kirchhoff as K
from flightid.models.terms import term_columns
from flightid.noise import add_noise
from flightid.simulation.independent import longitudinal as L
from local_slopes import band_figure, refined_local

ATTAS = Path(__file__).resolve().parents[2] / "shared" / "reference" / "attas"
STALL = {"a1": 25.0, "alpha_star": 0.20, "tau1": 0.3, "tau2": 0.4, "CD_sep": 0.05, "Cm_sep": -0.06}
OUTPUTS = ("V", "alpha", "q", "theta", "ax", "az", "qdot", "h")


def simulated_record(duration: float = 20.0):
    a = L.elevator_3211(unit=0.6, amplitude=-0.03, start=0.5)
    b = L.elevator_3211(unit=0.6, amplitude=-0.02, start=9.0)

    def pull(t):
        return -0.08 * min(max((t - 4) / 4, 0), 1) + 0.08 * min(max((t - 14) / 2, 0), 1) + a(t) + b(t)

    rec = L.independent_longitudinal_record(inputs=pull, duration=duration, V=90.0, stall=STALL, name="stall")
    return rec, add_noise(rec, 1.0, seed=1, channels=OUTPUTS)


def timed(f, *args, **kwargs):
    t0 = time.perf_counter()
    out = f(*args, **kwargs)
    return out, time.perf_counter() - t0


def print_parameters(parameters: dict, truth: dict | None = None) -> None:
    head = "| parameter | estimate | std |" + (" truth | z |" if truth else "")
    print(head)
    print("|" + " --- |" * (head.count("|") - 1))
    for p in K.KIRCHHOFF_PARAMETERS:
        v = parameters[p]
        std = v.get("std")
        row = f"| {p} | {v['value']:.4g} | {std:.3g} |" if std else f"| {p} | {v['value']:.4g} | - |"
        if truth:
            z = (v["value"] - truth[p]) / std if std else float("nan")
            row += f" {truth[p]:.4g} | {z:+.2f} |"
        print(row)


def print_fit(fits: dict, label: str) -> None:
    """Theil's U and R^2 per output of one or more fits ({name: outputs_fit})."""
    names = list(fits)
    print(f"\n{label}\n\n| output | " + " | ".join(f"{n} U | {n} R^2" for n in names) + " |")
    print("| --- |" + " --- | --- |" * len(names))
    for o in next(iter(fits.values())):
        print(f"| {o} | " + " | ".join(f"{fits[n][o]['theil_u']:.3f} | {fits[n][o]['R2']:.3f}" for n in names) + " |")


def simulated_part(smoke: bool):
    rec, noisy = simulated_record(10.0 if smoke else 20.0)
    est, seconds = timed(OutputError(model="kirchhoff", axis="longitudinal").fit, noisy)
    print(f"## Simulated stall: oem --model kirchhoff ({len(noisy)} samples, {seconds:.1f} s, "
          f"{est.diagnostics['iterations']} iterations, converged {est.diagnostics['converged']}; "
          f"x down to {rec['x'].min():.2f})\n")
    print_parameters(est.parameters, rec.meta["truth"])
    print_fit({"oem kirchhoff": est.diagnostics["outputs_fit"]}, "Fit per output (simulated)")
    return rec, noisy, est


def jsbsim_part():
    from flightid.manoeuvres import preset
    from flightid.simulation.jsbsim import simulate_jsbsim

    rec = simulate_jsbsim(preset("qstall"), 160.0, stall=True)
    noisy = add_noise(rec, 1.0, seed=1, channels=OUTPUTS)
    est, seconds = timed(OutputError(model="kirchhoff", axis="longitudinal").fit, noisy)
    print(f"\n## JSBSim ATTAS qstall, stall on: oem --model kirchhoff ({len(noisy)} samples, {seconds:.1f} s, "
          f"{est.diagnostics['iterations']} iterations; alpha up to {np.degrees(rec['alpha'].max()):.1f} deg)\n")
    print_parameters(est.parameters, rec.meta["truth"])
    print_fit({"oem kirchhoff": est.diagnostics["outputs_fit"]}, "Fit per output (JSBSim qstall)")
    long = add_noise(simulate_jsbsim(preset("qstall"), 160.0, stall=True, duration=120.0), 1.0, seed=1, channels=OUTPUTS)
    est_long, seconds = timed(OutputError(model="kirchhoff", axis="longitudinal").fit, long)
    t = est_long.diagnostics["timings"]
    print(f"\nspeed: {len(long)} samples, oem --model kirchhoff {seconds:.1f} s ({est_long.diagnostics['iterations']} "
          f"iterations, {t['per_iteration_s']:.2f} s each, start values {t['start_values_s']:.1f} s)")
    return noisy, est


#: fAttas_qst01's window after the horizontal stabiliser's trim (IHTRM -1.3 -> -2.3 deg at 16-24 s,
#: an input the model lacks), its segments (s) and the outputs whose biases the flown fit estimates
#: (the pitch gyro's among them: theta drifts 0.4 deg/s against the measured q).
QST_WINDOW, QST_SEGMENTS, QST_BIASES = (26.0, 120.0), 23.5, ["ax", "az", "qdot", "q"]
COEFFICIENT_OUTPUTS = ["CL", "CD", "Cm"]


def attas_consistency(rec) -> None:
    """The record's kinematics: theta against the integral of q, w against the accelerations,
    and the stabiliser trim (read from the text file's column 23, which the import leaves out)."""
    t, q, th, ph, r = rec.t, rec["q"], rec["theta"], rec["phi"], rec["r"]
    bias_q = float(np.mean(q * np.cos(ph) - r * np.sin(ph) - np.gradient(th, t)))
    u, w = rec["V"] * np.cos(rec["alpha"]), rec["V"] * np.sin(rec["alpha"])
    wdot = q * u - rec["p"] * rec["V"] * np.sin(rec["beta"]) + 9.81 * np.cos(th) * np.cos(ph) + rec["az"]
    ih = np.loadtxt(ATTAS / "fAttas_qst01.asc", usecols=22)
    early, late = ih[t < 16.0], ih[t >= QST_WINDOW[0]]
    print("\n### Why the flown model fails: the record's kinematics\n")
    print("| check | value |\n| --- | --- |")
    print(f"| q - dtheta/dt (mean; the pitch gyro's bias) | {bias_q:.5f} rad/s ({np.degrees(bias_q):.2f} deg/s) |")
    print(f"| theta drift of the integrated q over {t[-1]:.0f} s | {np.degrees(bias_q * t[-1]):.0f} deg |")
    for b, label in ((0.0, "as measured"), (bias_q, "q less its bias")):
        res = np.gradient(w, t) - (wdot - b * u)
        print(f"| dw/dt - (q u + g cos theta cos phi + az), mean, {label} | {np.mean(res):+.3f} m/s^2 |")
    print(f"| stabiliser IHTRM before 16 s / from {QST_WINDOW[0]:g} s | {early.min():.2f}..{early.max():.2f} / "
          f"{late.min():.2f}..{late.max():.2f} deg |")


def attas_coefficient_form(rec):
    """oem with the coefficients as outputs (FVSysID test case 27), both hystereses."""
    out = {}
    for model in ("kirchhoff", "kirchhoff-falling"):
        est, seconds = timed(OutputError(model=model, outputs=COEFFICIENT_OUTPUTS, axis="longitudinal").fit, rec)
        out[model] = est
        print(f"\n{model}: {seconds:.1f} s, {est.diagnostics['iterations']} iterations, converged "
              f"{est.diagnostics['converged']}")
    print("\n## fAttas_qst01: oem --model kirchhoff --outputs CL,CD,Cm (test case 27's form)\n")
    print_parameters(out["kirchhoff"].parameters)
    print("\n| coefficient | R^2 | Theil's U | R^2, kirchhoff-falling | U, kirchhoff-falling |\n| --- | --- | --- | --- | --- |")
    for c, f in out["kirchhoff"].fit.items():
        g = out["kirchhoff-falling"].fit[c]
        print(f"| {c} | {f['R2']:.3f} | {f['theil_u']:.3f} | {g['R2']:.3f} | {g['theil_u']:.3f} |")
    sep = out["kirchhoff"].diagnostics["stall_fit"]["separation_min"][0]
    print(f"\nseparation point along the record: down to {sep:.3f}")
    print("\nkirchhoff-falling:\n")
    print_parameters(out["kirchhoff-falling"].parameters)
    return out["kirchhoff"]


def attas_flown(rec, coef) -> None:
    """The flown models: the whole record with the defaults; the window after the trim in
    segments with the pitch-rate bias (linear; stall with the separation's shape held at the
    coefficient form's; stall all free)."""
    fits, runs = {}, {}
    window = rec.window(*QST_WINDOW)
    held = {p: coef.value(p) for p in ("x_a1", "x_alpha_star", "x_tau1", "x_tau2")}
    flown = dict(axis="longitudinal", input_hold="linear", segments=QST_SEGMENTS, biases=QST_BIASES,
                 jackknife_blocks=0)
    one = {"model": "kirchhoff", "separation": "free"}  # one stage, as given (the default is two stages)
    # the whole record without the stabiliser input, as this study measured it (tools/stall_stabiliser.py flies ih)
    cases = (("whole, linear", rec, {}), ("whole, kirchhoff", rec, {**one, "stabiliser_band": None}),
             ("window, linear", window, flown),
             ("window, kirchhoff held", window, {**flown, **one, "fix": held}))
    for name, r, options in cases:
        est, seconds = timed(OutputError(**{"axis": "longitudinal", **options}).fit, r)
        fits[name], runs[name] = est.diagnostics["outputs_fit"], est
        print(f"\n{name}: {len(r)} samples, {seconds:.1f} s, {est.diagnostics['iterations']} iterations, "
              f"converged {est.diagnostics['converged']}, CL_alpha {est.value('CL_alpha'):.3f}")
    start = runs["window, kirchhoff held"].values()
    free, seconds = timed(OutputError(model="kirchhoff", start=start, separation="free", **flown).fit, window)
    print(f"\nwindow, kirchhoff free from the held fit: {seconds:.1f} s, {free.diagnostics['iterations']} iterations, "
          f"converged {free.diagnostics['converged']}: " + ", ".join(
              f"{p} {free.value(p):.4g}" for p in ("x_a1", "x_alpha_star", "x_tau2", "CD_sep", "Cm_sep", "CL_alpha")))
    print_fit(fits, "## fAttas_qst01: the flown models, fit per output")
    print("\nThe flown stall model, window after the trim, segments, separation's shape held:\n")
    print_parameters(runs["window, kirchhoff held"].parameters)


def hysteresis_table(records: dict) -> None:
    """Both hystereses (tau2 always, tau2 only while alpha falls) in the coefficient form on each
    record: Theil's U per coefficient and tau2."""
    print("\n## Where tau2 acts: kirchhoff (always) against kirchhoff-falling (alpha falling only)\n")
    print("| record | model | CL U | CD U | Cm U | x_tau2 (s) |\n| --- | --- | --- | --- | --- | --- |")
    for name, rec in records.items():
        for model in ("kirchhoff", "kirchhoff-falling"):
            est = OutputError(model=model, outputs=COEFFICIENT_OUTPUTS, axis="longitudinal").fit(rec)
            print(f"| {name} | {model} | " + " | ".join(f"{est.fit[c]['theil_u']:.4f}" for c in COEFFICIENT_OUTPUTS)
                  + f" | {est.value('x_tau2'):.3f} +- {est.std('x_tau2'):.3f} |")


def attas_part():
    from flightid.importers import import_file

    (rec,) = import_file(ATTAS / "fAttas_qst01.asc")
    attas_consistency(rec)
    coef = attas_coefficient_form(rec)
    attas_flown(rec, coef)
    return rec, coef


def stepwise_local(record) -> dict:
    """Stepwise regression's chosen CL model (``flightid.structure``, defaults) and its
    dCL/dalpha along the record, binned by alpha as the Delta's readout is (equal counts,
    LOCAL_BINS): each bin's mean and that mean's std from the refit's covariance; the kept terms."""
    res = structure(record, "longitudinal")
    slope, G, C = derivative_along(res, record, "CL", "alpha")
    alpha = term_columns(record, "longitudinal", ["alpha"]).to_numpy()[:, 0]
    out = {"centres": [], "values": [], "std": [], "terms": list(res.coefficients["CL"].terms)}
    for rows in np.array_split(np.argsort(alpha, kind="stable"), LOCAL_BINS):
        g = G[rows].mean(axis=0)
        out["centres"].append(float(alpha[rows].mean()))
        out["values"].append(float(slope[rows].mean()))
        out["std"].append(float(np.sqrt(max(g @ C @ g, 0.0))))
    return out


def local_slopes(record, values: dict, x: np.ndarray) -> dict:
    """The refined Delta's binned local CL_alpha, stepwise regression's dCL/dalpha and the stall
    model's slopes along the record."""
    est = refined_local(record, "longitudinal", "alpha")
    local = est.diagnostics["local"]["CL_alpha"]
    alpha = K.measured_along([record])[0]["alpha"]
    grid = np.linspace(alpha.min(), alpha.max(), 200)
    held = values["CL_alpha"] * (0.5 * (1 + np.sqrt(np.clip(x, 0, 1)))) ** 2
    return {"local": local, "grid": grid, "steady": K.steady_lift_slope(values, grid), "alpha": alpha, "held": held,
            "delta_value": est.parameters["CL_alpha"], "stepwise": stepwise_local(record)}


def draw(panels: list[tuple[str, dict]], path: Path) -> None:
    band_figure([{"title": title, "xlabel": "alpha (deg)", "ylabel": "dCL/dalpha (1/rad)", "series": [
        {"x": np.degrees(s["local"]["centres"]), "y": s["local"]["values"], "std": s["local"]["std"], "fmt": "o-",
         "color": "C0", "label": "refined Delta local CL_alpha", "band_label": "refined Delta, bin std"},
        {"x": np.degrees(s["stepwise"]["centres"]), "y": s["stepwise"]["values"], "std": s["stepwise"]["std"],
         "fmt": "s--", "color": "C1", "label": "stepwise dCL/dalpha", "band_label": "stepwise, std of the bin mean"},
        {"x": np.degrees(s["grid"]), "y": s["steady"], "fmt": "-", "color": "C3", "label": "Kirchhoff, quasi-steady"},
        {"x": np.degrees(s["alpha"]), "y": s["held"], "fmt": ".", "color": "C2", "ms": 1.5,
         "label": "Kirchhoff, x held (along record)"}]} for title, s in panels], path)


def print_slopes(title: str, s: dict) -> None:
    print(f"\n{title}: refined Delta CL_alpha {s['delta_value']['value']:.3f} +- {s['delta_value']['std']:.3f}\n")
    sw = s["stepwise"]
    print(f"stepwise regression's CL terms: {', '.join(sw['terms'])}\n")
    print("| alpha (deg) | Delta local CL_alpha | bin std | Kirchhoff quasi-steady | alpha (deg) | stepwise dCL/dalpha |\n"
          "| --- | --- | --- | --- | --- | --- |")
    for a, v, sd, b, w, ws in zip(s["local"]["centres"], s["local"]["values"], s["local"]["std"], sw["centres"],
                                  sw["values"], sw["std"]):
        print(f"| {np.degrees(a):.1f} | {v:.2f} | {sd:.2f} | {float(np.interp(a, s['grid'], s['steady'])):.2f} "
              f"| {np.degrees(b):.1f} | {w:.2f} +- {ws:.2f} |")


def slopes_panel(title: str, label: str, rec, est) -> tuple:
    """The local lift slopes of ``rec`` against the stall model of ``est`` along it (its
    separation point from the measured alpha and alpha-dot), printed; (label, slopes) for the figure."""
    m = K.measured_along([rec])[0]
    s = local_slopes(rec, est.values(), K.separation_along(
        m["alpha"], m["alphadot"], rec.dt, *(est.value(f"x_{p}") for p in K.SEPARATION_PARAMETERS), False))
    print_slopes(title, s)
    return label, s


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--figure", default=None, help="PNG of the local lift slopes (default: none)")
    ap.add_argument("--smoke", action="store_true", help="the simulated record at 10 s, oem only")
    a = ap.parse_args(argv)
    warnings.simplefilter("ignore")  # the estimators' warnings: the tables say what matters here
    rec, noisy, est = simulated_part(a.smoke)
    if a.smoke:
        return
    panels = [slopes_panel("Simulated stall", "simulated stall (independent simulator)", noisy, est)]
    jrec, jest = jsbsim_part()
    panels.append(slopes_panel("JSBSim qstall", "JSBSim ATTAS qstall, stall on", jrec, jest))
    hysteresis = {"independent (two-sided truth)": noisy, "JSBSim qstall (two-sided XML)": jrec}
    if (ATTAS / "fAttas_qst01.asc").exists():
        qst, coef = attas_part()
        panels.append(slopes_panel("fAttas_qst01", "ATTAS fAttas_qst01", qst, coef))
        hysteresis["fAttas_qst01"] = qst
    else:
        print(f"\n{ATTAS} not found: the ATTAS part is left out")
    hysteresis_table(hysteresis)
    if a.figure:
        draw(panels, Path(a.figure))
        print(f"\nwrote {a.figure}")


if __name__ == "__main__":
    main()
