"""Stepwise regression on fAttasAilRud1 and on simulated records with a known extra term, by rule.

Not a :mod:`flightid.campaign`: the study is of the model-structure selection (the terms
``flightid structure`` keeps), not of an estimator's derivatives, which is what a campaign's
table holds.

    python tools/stepwise_study.py -o OUT [--seeds 10] [--smoke] [--part all|fourier|stall-rows|reconstructed] [--jobs N]

1. fAttasAilRud1 (aileron and rudder parts, reconstructed as tools/configs/attas_ailrud1.toml):
   stepwise regression over the lateral pool (``flightid structure``: the steps per
   coefficient, OUT/attas/structure.md, the model file OUT/attas/model.toml); then ls, oem and
   fem with the contract's linear model and with the chosen model: Cn_r and Cy_dr with their
   stds, and whether the three methods agree within them.
2. Recovery over noise seeds: case 5 (aileron then rudder) with a known cubic term
   (Cn += K beta^3) flown in the 3-DOF model and in the JSBSim ATTAS (``nonlinear``), and the
   aileron-rudder multisine with a control product in Cl (Cl += K da dr, JSBSim), 1 % noise; per seed whether stepwise regression finds exactly the true extra terms, and the
   largest |refit - truth| / std over the chosen model's parameters (z) of least squares
   (coloured-residual stds) and of output error on the chosen model; the timing of the search.
   2b. The longitudinal axis (:data:`LONGITUDINAL_GENERATORS`): Cm or CL += K alpha^2 in the
   independent longitudinal generator, Cm += K alpha^2 and CD += K de^2 in the JSBSim ATTAS
   (elv3211, and qstall with the stall model off; CD de^2 alone on the 5 deg pull, qstall5,
   which stays under the 12 deg where the ATTAS's lift-loss table starts), the same per-seed
   table (``--part stall-rows``: the qstall rows of parts 2b, 3, 4 and 6 alone).
   2c. JSBSim Cm += -20 alpha^2 on longer records (:data:`LONGITUDINAL_LENGTHS`): the seeds
   with exactly the true term, and with alpha**3 in its place.
   2d. The same term on elv3211 by the channel the noise is on (:data:`NOISE_ON`, one flight and
   four stacked, three times the seeds) and by its size (:data:`ALPHA2_SIZES`: the share of Cm's
   sum of squares the term adds beyond the linear model, with and without alpha**3, against 1/N).
3. No term to find: the JSBSim ATTAS as it is, case 5 (lateral), elv3211, the 60 s phugoid
   elvpulse and the quasi-steady stall's two pulls (longitudinal), the same seeds: in how many
   stepwise regression keeps no extra term.
4. The rules compared (:data:`RULES`: the default PSE on the measured channels, the same on the
   flow angles smoothed and with every noisy motion channel smoothed, the PSE
   with the residual variance of the linear or the full-pool fit as sigma_max^2, the F test on
   the coloured residuals' effective sample size): per generator the seeds with exactly the true terms, per no-term
   record the seeds with no extra term (plus the 3-DOF model and the independent transport
   generator, both axes), and the extra terms each rule keeps on fAttasAilRud1 and fAttasElv1.
5. The smoothing choice (:data:`SMOOTHING_ROWS`, three times the seeds): a power of alpha on the
   phugoid and on elv3211, the channels as measured against the flow angles smoothed, and the
   no-term phugoid on the reconstructed record (the seeds).
6. The Fourier smoothing (``--part fourier`` runs only this part; ``--jobs`` processes): every
   row of parts 2 to 5 (part 5's smoothing rows and 2d's noise-channel rows over three times
   the seeds), the seeds with exactly the true terms for each setting of ``smoothing``
   (:data:`FOURIER_SETTINGS`: the channels as measured, the flow angles by Savitzky-Golay, the
   flow angles or every noisy motion channel by the global Fourier smoother, the flow angles so
   followed by the exchange of near-collinear powers on the measured channels), and the extra
   terms each keeps on fAttasAilRud1 and fAttasElv1.
5. The detection limit: JSBSim Cn += K beta^3 for the sizes :data:`DETECTION_SIZES` on the
   records :data:`DETECTION_RECORDS` (case 5 of 20 and 40 s, case 5 flown two and four times
   and stacked, the 18 s aileron-rudder multisine): the seeds with exactly the true term.
7. The search on the reconstructed record (``--part reconstructed`` runs only this part): every
   row of parts 2 to 5 over the seeds, exactly the true terms on the records as measured and
   reconstructed (``FlightPathReconstruction``'s defaults), and on fAttasAilRud1 and fAttasElv1
   the extra terms before and after their configs' reconstruction.

Writes OUT/summary.md (the tables of docs/studies/stepwise.md). Part 1 needs
../shared/reference/attas/ (left out, with a line saying so, where it is absent).
``--smoke``: parts 2, 2b, 4, 5, 6 and 7 with two seeds of one generator each, two rules and one term
size (that the tool runs, not a study).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

REPO = Path(__file__).resolve().parents[1]

from flightid.errors import FlightIDError
from flightid.estimators import make_estimator
from flightid.coefficients import coefficient_table
from flightid.estimators.structure import structure
from flightid.models.terms import term_columns
from flightid.models.model_file import contract_terms
from flightid.manoeuvres import preset, quasi_steady_stall
from flightid.report.markdown import Table, markdown_table
from flightid.report.structure import steps_table, write_structure
from flightid.runs import MethodSpec, read_config, run
from flightid.models.terms import parse_term
from flightid.noise import add_noise
from flightid.simulation import simulate
from flightid.simulation.independent.longitudinal import independent_longitudinal_record
from flightid.simulation.independent.transport import transport_record

LINEAR = ("beta", "p", "r", "da", "dr")
#: the simulated truths: label -> (simulator, {power or product term: K}, manoeuvre); the JSBSim
#: term at two sizes, about the PSE's detection limit (a term must explain 1/N of the
#: coefficient's variance); a control product in Cl flown on the aileron-rudder multisine
#: (both surfaces at once, so that their product moves)
GENERATORS = {"3-DOF": ("lateral", {"Cn_beta3": -40.0}, "case5"), "JSBSim": ("jsbsim", {"Cn_beta3": -60.0}, "case5"),
              "JSBSim, smaller term": ("jsbsim", {"Cn_beta3": -30.0}, "case5"),
              "3-DOF, roll-rate cube": ("lateral", {"Cl_p3": -1.0e4}, "case5"),
              "JSBSim, aileron-rudder product (msine_ar)": ("jsbsim", {"Cl_da*dr": -1.0}, "msine_ar")}
#: the longitudinal truths: label -> (simulator, {power term: K}, manoeuvre); alpha absolute,
#: so alpha^2 is mostly alpha and the constant, and only the excursion's square tells it apart
LONGITUDINAL_GENERATORS = {
    "independent, Cm alpha^2": ("independent", {"Cm_alpha2": -10.0}, "elv3211"),
    "independent, CL alpha^2": ("independent", {"CL_alpha2": -20.0}, "elv3211"),
    "JSBSim, Cm alpha^2 (elv3211)": ("jsbsim", {"Cm_alpha2": -20.0}, "elv3211"),
    "JSBSim, Cm alpha^2 (qstall, stall off)": ("jsbsim", {"Cm_alpha2": -5.0}, "qstall"),
    "JSBSim, CD de^2 (qstall, 5 deg pull, stall off)": ("jsbsim", {"CD_de2": 2.0}, "qstall5"),
    "JSBSim, CD de^2 and Cm alpha^2 (qstall, stall off)": ("jsbsim", {"CD_de2": 2.0, "Cm_alpha2": -5.0}, "qstall")}
#: the detection limit: JSBSim Cn += K beta^3 on these records (label -> (preset, duration,
#: flights stacked)), K in DETECTION_SIZES
DETECTION_RECORDS = {"case5, 20 s": ("case5", None, 1), "case5, 40 s": ("case5", 40.0, 1),
                     "case5 twice": ("case5", None, 2), "case5 four times": ("case5", None, 4),
                     "msine_ar, 18 s": ("msine_ar", None, 1)}
DETECTION_SIZES = (-15.0, -30.0, -45.0, -60.0, -120.0, -200.0)
#: the selection rules compared: label -> StepwiseRegression options
RULES = {"PSE, total variance (default)": {}, "PSE, flow angles smoothed": {"smoothing": "angles"},
         "PSE, every noisy motion channel smoothed": {"smoothing": "auto"},
         "PSE, linear-model residual variance": {"pse_variance": "linear"},
         "PSE, full-pool residual variance": {"pse_variance": "pool"},
         "F test 0.99, coloured N_eff": {"criterion": "f_test"}}
#: records without an extra term: label -> (axis, function of the seed giving the record)
NO_TERM = {"JSBSim lateral (case5)": ("lateral", lambda s: simulate(preset("case5"), "jsbsim", noise_pct=1.0, seed=s)),
           "JSBSim longitudinal (elv3211)": ("longitudinal",
                                             lambda s: simulate(preset("elv3211"), "jsbsim", noise_pct=1.0, seed=s)),
           "JSBSim longitudinal phugoid (elvpulse, 60 s)": (
               "longitudinal", lambda s: simulate(preset("elvpulse"), "jsbsim", noise_pct=1.0, seed=s)),
           "JSBSim longitudinal qstall (stall off, 45 s)": (
               "longitudinal", lambda s: simulate(preset("qstall"), "jsbsim", noise_pct=1.0, seed=s)),
           "JSBSim longitudinal qstall, 5 deg pull (stall off, 45 s)": (
               "longitudinal", lambda s: simulate(manoeuvre("qstall5"), "jsbsim", noise_pct=1.0, seed=s)),
           "3-DOF lateral (case5)": ("lateral", lambda s: simulate(preset("case5"), "lateral", noise_pct=1.0, seed=s)),
           "transport lateral": ("lateral", lambda s: transport_record("lateral", noise_pct=1.0, seed=s, nonlinear={})),
           "transport longitudinal": ("longitudinal",
                                      lambda s: transport_record("longitudinal", noise_pct=1.0, seed=s, nonlinear={}))}
NAMED = ("Cn_r", "Cy_dr")
#: manoeuvres of this study that are not presets: the quasi-steady stall with a 5 deg pull (the
#: preset's is 8 deg), which decelerates less and keeps alpha under the 12 deg where the JSBSim
#: ATTAS's lift-loss table (aero/attas/CL-stall, there whenever the Kirchhoff model is off) starts
STUDY_MANOEUVRES = {"qstall5": lambda: quasi_steady_stall(pull_deg=-5.0)}


def manoeuvre(case: str):
    """The preset ``case`` or the study's own manoeuvre of that name (:data:`STUDY_MANOEUVRES`)."""
    if case in STUDY_MANOEUVRES:
        m = STUDY_MANOEUVRES[case]()
        m.name = case
        return m
    return preset(case)


def md(frame: pd.DataFrame) -> str:
    return markdown_table(Table(list(frame.columns), [[str(v) for v in row] for row in frame.itertuples(index=False)]))


def attas_run(out: Path, name: str = "ailrud1", axis: str = "lateral"):
    """tools/configs/attas_NAME.toml run with ls only (its records reconstructed as it says)."""
    config = read_config(REPO / "tools" / "configs" / f"attas_{name}.toml")
    config = dataclasses.replace(config, methods=[MethodSpec("ls", "ls", {"axis": axis})])
    return run(config, output=out / f"attas_{name}_run", force=True, progress=False)


def attas_records(out: Path, name: str = "ailrud1", axis: str = "lateral", measured: bool = False) -> list:
    """The reconstructed records of tools/configs/attas_NAME.toml (a run of ls only): for
    fAttasAilRud1 its aileron and rudder parts; ``measured``: the same before the reconstruction."""
    res = attas_run(out, name, axis)
    return [r for r in (res.measured if measured else res.records) if r.name.startswith(f"{name}_") or name == "elv1"]


def attas_part(out: Path) -> str:
    """Part 1: the stepwise steps on fAttasAilRud1 and the methods with and without the chosen model."""
    try:
        recs = attas_records(out)
    except FlightIDError as exc:
        return f"## fAttasAilRud1\n\nleft out: {exc}\n"
    result = structure(recs, "lateral")
    write_structure(result, out / "attas", force=True)
    parts = ["## fAttasAilRud1: the steps", f"{result.samples} samples, {len(result.pool)} candidates, "
             f"{result.seconds:.2f} s (2 cores, shared with other helpers)."]
    for coef, s in result.coefficients.items():
        extra = [t for t in s.terms if t not in LINEAR]
        parts += [f"### {coef}: kept {', '.join(extra) or 'no extra term'}", markdown_table(steps_table(s))]
    rows = []
    for label, model in (("linear", None), ("stepwise", result.model)):
        for method in ("ls", "oem", "fem"):
            t0 = time.perf_counter()
            est = make_estimator(method, model=model, axis="lateral").fit(recs)
            rows.append({"model": label, "method": method, "seconds": f"{time.perf_counter() - t0:.1f}",
                         **{p: f"{est.value(p):+.4f} ({est.std(p) or float('nan'):.4f})" for p in NAMED}})
    table = pd.DataFrame(rows)
    parts += ["## Cn_r and Cy_dr by ls, oem, fem: linear model and stepwise model", md(table),
              agreement(rows)]
    return "\n\n".join(parts) + "\n"


def agreement(rows: list[dict]) -> str:
    """Per model and parameter: the largest pairwise difference of the methods in units of the
    combined std sqrt(s_a^2 + s_b^2)."""
    lines = []
    for model in dict.fromkeys(r["model"] for r in rows):
        for p in NAMED:
            vals = [tuple(float(x.strip("()")) for x in r[p].split()) for r in rows if r["model"] == model]
            z = max(abs(a[0] - b[0]) / np.hypot(a[1], b[1]) for i, a in enumerate(vals) for b in vals[i + 1:])
            lines.append(f"- {model} model, {p}: largest difference between two methods {z:.1f} combined stds")
    return "\n".join(lines)


def recovery(generator: str, seeds) -> tuple[pd.DataFrame, dict]:
    """Part 2 for one generator: per seed the extra terms found, exact or not, the refit."""
    model, nonlinear, case = GENERATORS[generator]
    want, values = true_terms(nonlinear, "lateral")
    rows, times = [], []
    for seed in seeds:
        rec = simulate(preset(case), model, noise_pct=1.0, seed=seed, nonlinear=nonlinear)
        result = structure(rec, "lateral")
        times.append(result.seconds)
        found = {c: [t for t in s.terms if t not in LINEAR] for c, s in result.coefficients.items()}
        exact = all(found[c] == want.get(c, []) for c in found)
        truth = {**rec.meta["truth"], **values}
        z = {name: abs(p["value"] - truth[name]) / p["std"] for s in result.coefficients.values()
             for name, p in s.parameters.items() if name in truth and p["std"]}
        oem = make_estimator("oem", model=result.model, axis="lateral").fit(rec)
        zo = {n: abs(oem.value(n) - truth[n]) / oem.std(n) for n in oem.parameters if n in truth and oem.std(n)}
        worst, worst_oem = max(z, key=z.get), max(zo, key=zo.get)
        rows.append({"generator": generator, "seed": seed,
                     "extra terms found": "; ".join(f"{c}: {', '.join(t)}" for c, t in found.items() if t) or "none",
                     "exactly the true ones": exact, "ls: largest z": f"{z[worst]:.2f} ({worst})",
                     "ls within 3 std": z[worst] <= 3.0, "oem: largest z": f"{zo[worst_oem]:.2f} ({worst_oem})",
                     "oem within 3 std": zo[worst_oem] <= 3.0})
    return pd.DataFrame(rows), {"mean_s": float(np.mean(times)), "max_s": float(np.max(times))}


COEF_EXACT = "exact in the term's coefficient"


def longitudinal_record(simulator: str, nonlinear: dict, case: str, seed: int):
    """A longitudinal record with the known terms, 1 % noise: the independent generator (its own
    3-2-1-1) or the JSBSim ATTAS flying the preset ``case``."""
    if simulator == "independent":
        return add_noise(independent_longitudinal_record(nonlinear=nonlinear), 1.0, seed)
    return simulate(manoeuvre(case), "jsbsim", noise_pct=1.0, seed=seed, nonlinear=nonlinear)


def true_terms(nonlinear: dict, axis: str) -> dict:
    """{coefficient: [canonical term]} and {parameter: K} of power terms {"Cm_alpha2": K} and
    product terms {"Cl_da*dr": K}."""
    terms, values = {}, {}
    for name, k in nonlinear.items():
        coef, x = name.split("_", 1)
        term = parse_term(x if "*" in x else f"{x[:-1]}**{x[-1]}", axis).name
        terms.setdefault(coef, []).append(term)
        values[f"{coef}_{term}"] = float(k)
    return terms, values


def longitudinal_recovery(label: str, seeds) -> pd.DataFrame:
    """Part 2b for one longitudinal generator: per seed the extra terms found, exact or not, the
    largest |refit - truth| / std of ls (the search's refit) and of oem on the chosen model."""
    simulator, nonlinear, case = LONGITUDINAL_GENERATORS[label]
    want, values = true_terms(nonlinear, "longitudinal")
    rows = []
    for seed in seeds:
        rec = longitudinal_record(simulator, nonlinear, case, seed)
        result = structure(rec, "longitudinal")
        found = extra_terms(result)
        truth = {**rec.meta["truth"], **values}
        z = {n: abs(p["value"] - truth[n]) / p["std"] for s in result.coefficients.values()
             for n, p in s.parameters.items() if n in truth and p["std"]}
        oem = make_estimator("oem", model=result.model, axis="longitudinal").fit(rec)
        zo = {n: abs(oem.value(n) - truth[n]) / oem.std(n) for n in oem.parameters if n in truth and oem.std(n)}
        worst, worst_oem = max(z, key=z.get), max(zo, key=zo.get)
        term = next(iter(values))
        rows.append({"generator": label, "seed": seed,
                     "extra terms found": "; ".join(f"{c}: {', '.join(t)}" for c, t in found.items() if t) or "none",
                     "exactly the true ones": all(found[c] == want.get(c, []) for c in found),
                     COEF_EXACT: all(found[c] == want[c] for c in want),
                     f"{term} by oem": f"{oem.value(term):.3f} ({oem.std(term) or float('nan'):.3f})"
                     if term in oem.parameters else "–",
                     "ls: largest z": f"{z[worst]:.2f} ({worst})", "ls within 3 std": z[worst] <= 3.0,
                     "oem: largest z": f"{zo[worst_oem]:.2f} ({worst_oem})", "oem within 3 std": zo[worst_oem] <= 3.0})
    return pd.DataFrame(rows)


def longitudinal_part(seeds, labels=tuple(LONGITUDINAL_GENERATORS)) -> str:
    """Part 2b: the longitudinal generators' recovery tables and a summary line each."""
    parts = ["## Recovery of a known longitudinal term over noise seeds (1 % noise)"]
    for label in labels:
        table = longitudinal_recovery(label, seeds)
        n = len(table)
        parts += [f"### {label}: {LONGITUDINAL_GENERATORS[label][1]}", md(table),
                  f"{label}: exactly the true terms in {int(table['exactly the true ones'].sum())} of {n} seeds "
                  f"(in the term's coefficient: {int(table[COEF_EXACT].sum())}); "
                  f"every refit derivative within 3 std in {int(table['ls within 3 std'].sum())} of {n} (ls), "
                  f"{int(table['oem within 3 std'].sum())} of {n} (oem on the chosen model)"]
    return "\n\n".join(parts)


#: the JSBSim Cm += -20 alpha^2 on longer longitudinal records: label -> (preset, flights stacked)
LONGITUDINAL_LENGTHS = {"elv3211": ("elv3211", 1), "elv3211 twice": ("elv3211", 2),
                        "elv3211 four times": ("elv3211", 4), "elvpulse, 60 s": ("elvpulse", 1),
                        "qstall, 45 s (stall off)": ("qstall", 1)}


def longitudinal_length_part(seeds, records=tuple(LONGITUDINAL_LENGTHS), k: float = -20.0) -> str:
    """Part 2c: the seeds in which the default finds exactly Cm += k alpha^2 (JSBSim) and no
    other term, and those in which ``alpha**3`` takes its place, per record."""
    rows = []
    for label in records:
        case, flights = LONGITUDINAL_LENGTHS[label]
        exact = cube = samples = 0
        for seed in seeds:
            recs = [simulate(preset(case), "jsbsim", noise_pct=1.0, seed=100 * f + seed, nonlinear={"Cm_alpha2": k})
                    for f in range(flights)]
            samples = sum(len(r) for r in recs)
            found = extra_terms(structure(recs, "longitudinal"))
            exact += found == {"CL": [], "CD": [], "Cm": ["alpha2"]}
            cube += "alpha**3" in found["Cm"] and "alpha2" not in found["Cm"]
        rows.append({"record": label, "samples": samples, "exactly Cm alpha2": exact, "Cm alpha**3 instead": cube})
    return (f"## JSBSim Cm += {k:g} alpha^2 by record length (of {len(seeds)} seeds, 1 % noise)\n\n"
            + md(pd.DataFrame(rows)))


#: Part 2d: the JSBSim Cm += K alpha^2 on elv3211, by the channels the 1 % noise is on (one
#: clean flight, the noise added: label -> channels, None the study's records' channels)
NOISE_ON = {"the coefficient only (qdot)": ("qdot",), "alpha only": ("alpha",), "q only": ("q",),
            "every channel (the study's records)": None}
#: and by the term's size K
ALPHA2_SIZES = (-5.0, -10.0, -20.0, -30.0)


def alpha2_noise_part(seeds, k: float = -20.0, flights=(1, 4)) -> str:
    """Part 2d, first table: in how many seeds the default finds exactly Cm += k alpha^2 (and
    alpha**3 in its place) when the noise is on one channel only, on one flight and on the same
    flight stacked with other noise draws: noise on the coefficient alone (white, no error in
    the regressors) is what stacking averages out; errors in the regressors bias the choice."""
    clean = simulate(preset("elv3211"), "jsbsim", noise_pct=0.0, seed=0, nonlinear={"Cm_alpha2": k})
    rows = []
    for label, channels in NOISE_ON.items():
        row = {"noise on": label}
        for n in flights:
            hits = cube = 0
            for seed in seeds:
                found = extra_terms(structure([add_noise(clean, 1.0, 100 * f + seed, channels) for f in range(n)],
                                              "longitudinal"))
                hits += found == {"CL": [], "CD": [], "Cm": ["alpha2"]}
                cube += found["Cm"] == ["alpha**3"]
            row[f"{n} flight{'s' if n > 1 else ''} ({n * len(clean)} samples)"] = f"{hits} ({cube})"
        rows.append(row)
    return (f"## JSBSim Cm += {k:g} alpha^2 on elv3211: by the channel the noise is on (of {len(seeds)} seeds; "
            "in brackets alpha**3 in its place)\n\n" + md(pd.DataFrame(rows)))


def unexplained(A: np.ndarray, y: np.ndarray) -> float:
    """The residual sum of squares of y fitted on an intercept and the columns of ``A``."""
    D = np.column_stack([np.ones(len(y)), A])
    r = y - D @ np.linalg.lstsq(D, y, rcond=None)[0]
    return float(r @ r)


def alpha2_size_part(seeds, sizes=ALPHA2_SIZES) -> str:
    """Part 2d, second table: per size K of Cm += K alpha^2 on elv3211 the alpha excursion, the
    share of Cm's sum of squares about its mean that the term adds beyond the linear model and
    beyond the linear model with alpha**3 (on the clean flight), against 1/N (what the PSE asks
    of a term), and the seeds (1 % noise) with exactly the term and with alpha**3 in its place."""
    rows = []
    for k in sizes:
        clean = simulate(preset("elv3211"), "jsbsim", noise_pct=0.0, seed=0, nonlinear={"Cm_alpha2": k})
        cols = term_columns(clean, "longitudinal", ["alpha", "q", "de", "alpha**2", "alpha**3"]).to_numpy()
        cm = coefficient_table(clean, "longitudinal")["Cm"].to_numpy()
        sst = float(((cm - cm.mean()) ** 2).sum())
        share = [unexplained(cols[:, keep], k * cols[:, 3]) / sst for keep in ([0, 1, 2], [0, 1, 2, 4])]
        hits = cube = 0
        for seed in seeds:
            found = extra_terms(structure(simulate(preset("elv3211"), "jsbsim", noise_pct=1.0, seed=seed,
                                                   nonlinear={"Cm_alpha2": k}), "longitudinal"))
            hits += found == {"CL": [], "CD": [], "Cm": ["alpha2"]}
            cube += found["Cm"] == ["alpha**3"]
        alpha = np.degrees(clean["alpha"])
        rows.append({"K": f"{k:g}", "alpha (deg)": f"{alpha.min():.2f} to {alpha.max():.2f}",
                     "share beyond the linear model": f"{share[0]:.2e}", "share beyond it and alpha**3": f"{share[1]:.2e}",
                     "1/N": f"{1 / len(clean):.2e}", "exactly Cm alpha2": hits, "alpha**3 instead": cube})
    return (f"## JSBSim Cm += K alpha^2 on elv3211: by the term's size (of {len(seeds)} seeds, 1 % noise; the shares "
            "of Cm's sum of squares on the clean flight)\n\n" + md(pd.DataFrame(rows)))


def detection_part(seeds, records=tuple(DETECTION_RECORDS), sizes=DETECTION_SIZES) -> str:
    """Part 5: the seeds (of ``seeds``) in which the default finds exactly Cn += K beta^3 and no
    other term, per term size K and record (several flights: their samples stacked, each flight
    its own noise seed)."""
    rows = []
    for label in records:
        case, duration, flights = DETECTION_RECORDS[label]
        extra = {} if duration is None else {"duration": duration}
        row, samples = {}, 0
        for k in sizes:
            hits = departed = 0
            for seed in seeds:
                recs = [simulate(preset(case), "jsbsim", noise_pct=1.0, seed=100 * f + seed,
                                 nonlinear={"Cn_beta3": k}, **extra) for f in range(flights)]
                samples = sum(len(r) for r in recs)
                departed += any((r.meta.get("excursion") or {}).get("left_linear_range") for r in recs)
                found = extra_terms(structure(recs, "lateral"))
                hits += found == {"Cy": [], "Cl": [], "Cn": ["beta**3"]}
            row[f"K = {k:g}"] = f"{hits}" + (f" ({departed} left the linear range)" if departed else "")
        rows.append({"record": label, "samples": samples, **row})
    return (f"## Detection limit: JSBSim Cn += K beta^3, exactly the true term (of {len(seeds)} seeds, 1 % noise; "
            "in brackets the seeds whose flight left the linear range: the sideslip diverges)\n\n"
            + md(pd.DataFrame(rows)))


#: the no-term records of the invention table: (axis, manoeuvre)
INVENTION_CASES = (("lateral", "case5"), ("longitudinal", "elv3211"), ("longitudinal", "elvpulse"),
                   ("longitudinal", "qstall"), ("longitudinal", "qstall5"))


def invention(seeds, cases=INVENTION_CASES) -> pd.DataFrame:
    """Records with no extra term (the JSBSim ATTAS as it is, 1 % noise): per axis the seeds in
    which stepwise regression keeps no term beyond the linear ones."""
    rows = []
    for axis, case in cases:
        found = []
        for seed in seeds:
            result = structure(simulate(manoeuvre(case), "jsbsim", noise_pct=1.0, seed=seed), axis)
            extra = {c: [t for t in s.terms if t not in contract_terms(axis)[c]] for c, s in result.coefficients.items()}
            found.append("; ".join(f"{c}: {', '.join(t)}" for c, t in extra.items() if t))
        rows.append({"axis": axis, "manoeuvre": case, "seeds": len(found),
                     "seeds with no extra term": sum(not f for f in found),
                     "terms invented": " / ".join(f for f in found if f) or "none"})
    return pd.DataFrame(rows)


def extra_terms(result) -> dict:
    """{coefficient: the kept terms beyond the contract's linear ones} of a structure result."""
    lin = contract_terms(result.axis)
    return {c: [t for t in s.terms if t not in lin[c]] for c, s in result.coefficients.items()}


def rules_part(out: Path, seeds, gens, no_term=tuple(NO_TERM), real=True) -> str:
    """Part 4: per rule the recovery rate of each generator, the no-term rate of each record
    without an extra term and the extra terms on the real records."""
    rows = {rule: {} for rule in RULES}
    for g in gens:
        model, nonlinear, case = GENERATORS[g]
        want = true_terms(nonlinear, "lateral")[0]
        for seed in seeds:
            rec = simulate(preset(case), model, noise_pct=1.0, seed=seed, nonlinear=nonlinear)
            for rule, opts in RULES.items():
                found = extra_terms(structure(rec, "lateral", **opts))
                ok = all(found[c] == want.get(c, []) for c in found)
                rows[rule][f"{g}: {nonlinear}, exactly the true term"] = rows[rule].get(
                    f"{g}: {nonlinear}, exactly the true term", 0) + ok
    for label in no_term:
        axis, fly = NO_TERM[label]
        for seed in seeds:
            rec = fly(seed)
            for rule, opts in RULES.items():
                key = f"no term, {label}: no extra term"
                rows[rule][key] = rows[rule].get(key, 0) + (not any(extra_terms(structure(rec, axis, **opts)).values()))
    table = pd.DataFrame(rows)
    table.index.name = f"row (of {len(seeds)} seeds)"
    return "## The rules compared\n\n" + md(table.reset_index()) + "\n\n" + (attas_rules(out) if real else "")


def attas_rules(out: Path, rules=None, key: str = "rule") -> str:
    """Per rule (label -> structure options; None: :data:`RULES`) the extra terms kept on
    fAttasAilRud1 (lateral) and fAttasElv1 (longitudinal), and the channels smoothed."""
    rows = []
    for name, axis in (("ailrud1", "lateral"), ("elv1", "longitudinal")):
        try:
            recs = attas_records(out, name, axis)
        except FlightIDError as exc:
            return f"real records left out: {exc}\n"
        for rule, opts in (RULES if rules is None else rules).items():
            result = structure(recs, axis, **opts)
            found = extra_terms(result)
            rows.append({"record": {"ailrud1": "fAttasAilRud1", "elv1": "fAttasElv1"}[name], key: rule,
                         "channels smoothed": "; ".join(f"{r}: {', '.join(c)}" for r, c in result.smoothed.items()) or "–",
                         "extra terms (total)": sum(len(t) for t in found.values()),
                         **{c: ", ".join(t) or "–" for c, t in found.items()}})
    return "### Extra terms kept on the real records\n\n" + "\n\n".join(
        md(pd.DataFrame([r for r in rows if r["record"] == rec]).drop(columns="record")) + f"\n\n({rec})"
        for rec in dict.fromkeys(r["record"] for r in rows)) + "\n"


#: Part 5, the smoothing choice: (preset, the true term or None) -> in how many seeds the
#: search keeps exactly it, on the measured channels, the flow angles smoothed and (the no-term
#: phugoid) the reconstructed record
SMOOTHING_ROWS = (("elvpulse", None), ("elvpulse", ("Cm_alpha2", -20.0)), ("elvpulse", ("Cm_alpha3", -200.0)),
                  ("elv3211", ("Cm_alpha2", -20.0)), ("elv3211", ("Cm_alpha3", -200.0)))
POWER_NAMES = {"Cm_alpha2": "alpha2", "Cm_alpha3": "alpha**3"}


def smoothing_part(seeds, reconstructed_seeds, rows_=SMOOTHING_ROWS) -> str:
    """Part 5: the default (channels as measured) against ``smoothing="angles"`` where a term
    is a power of alpha, and the phugoid's invented terms on the reconstructed record."""
    from flightid import FlightPathReconstruction

    rows = []
    for case, term in rows_:
        want = {"CL": [], "CD": [], "Cm": [POWER_NAMES[term[0]]] if term else []}
        counts = {"measured (default)": 0, "angles smoothed": 0, "reconstructed record": 0}
        for seed in seeds:
            rec = simulate(preset(case), "jsbsim", noise_pct=1.0, seed=seed, nonlinear=dict([term]) if term else {})
            counts["measured (default)"] += extra_terms(structure([rec], "longitudinal")) == want
            counts["angles smoothed"] += extra_terms(structure([rec], "longitudinal", smoothing="angles")) == want
            if term is None and seed in reconstructed_seeds:
                corrected = FlightPathReconstruction().fit(rec).records[0]
                counts["reconstructed record"] += extra_terms(structure([corrected], "longitudinal")) == want
        rows.append({"record": case, "true term": f"{term[0]} = {term[1]:g}" if term else "none", "seeds": len(seeds),
                     **{k: (f"{v} of {len(reconstructed_seeds)}" if k == "reconstructed record" else v)
                        for k, v in counts.items() if term is None or k != "reconstructed record"}})
    return ("## The smoothing choice: exactly the true term (1 % noise, JSBSim)\n\n" + md(pd.DataFrame(rows).fillna("")))


#: Part 6, the Fourier smoothing: the settings of ``smoothing`` compared on every row above
FOURIER_SETTINGS = {"none (default)": "none", "angles (Savitzky-Golay)": "angles", "fourier": "fourier",
                    "fourier-exchange": "fourier-exchange", "fourier-motion": "fourier-motion"}
#: Row labels of longer records (several flights stacked, 40-60 s) and their rough cost, so the
#: pool starts them first and the short rows fill in at the end.
_LONG_ROWS = (("four times", 4), ("x4", 4), ("elvpulse", 3), ("60 s", 3), ("twice", 2), ("40 s", 2), ("45 s", 2))
_FOURIER_ROWS: list = []  # (part, row, axis, records of a seed, wanted extra terms, seeds): set before the workers fork


def _jsbsim(case, seed, nonlinear=None, flights=1, **extra):
    return [simulate(preset(case), "jsbsim", noise_pct=1.0, seed=100 * f + seed, nonlinear=nonlinear or {}, **extra)
            for f in range(flights)]


def _lateral_want(nonlinear):
    want = true_terms(nonlinear, "lateral")[0]
    return {c: want.get(c, []) for c in ("Cy", "Cl", "Cn")}


def _longitudinal_want(nonlinear):
    want = true_terms(nonlinear, "longitudinal")[0]
    return {c: want.get(c, []) for c in ("CL", "CD", "Cm")}


def fourier_rows(long_seeds, seeds, smoke=False) -> list:
    """Every row of parts 2 to 5 as (part, row, axis, function of the seed giving the records,
    the extra terms wanted per coefficient, seeds); ``smoke``: one row."""
    from functools import partial as p_

    rows = [("5", f"{case}, {f'{t[0]} = {t[1]:g}' if t else 'no term'}", "longitudinal",
             p_(_jsbsim, case, nonlinear=dict([t]) if t else {}),
             {"CL": [], "CD": [], "Cm": [POWER_NAMES[t[0]]] if t else []}, long_seeds) for case, t in SMOOTHING_ROWS]
    if smoke:
        return rows[1:2]
    for g, (model, nonlinear, case) in GENERATORS.items():
        fly = p_(lambda m, n, c, seed: [simulate(preset(c), m, noise_pct=1.0, seed=seed, nonlinear=n)], model, nonlinear, case)
        rows.append(("2", g, "lateral", fly, _lateral_want(nonlinear), seeds))
    for g, (simulator, nonlinear, case) in LONGITUDINAL_GENERATORS.items():
        fly = p_(lambda sim, n, c, seed: [longitudinal_record(sim, n, c, seed)], simulator, nonlinear, case)
        rows.append(("2b", g, "longitudinal", fly, _longitudinal_want(nonlinear), seeds))
    alpha2 = {"CL": [], "CD": [], "Cm": ["alpha2"]}
    for label, (case, flights) in LONGITUDINAL_LENGTHS.items():
        rows.append(("2c", f"Cm alpha^2 = -20, {label}", "longitudinal",
                     p_(_jsbsim, case, nonlinear={"Cm_alpha2": -20.0}, flights=flights), alpha2, seeds))
    for label, channels in NOISE_ON.items():
        for n in (1, 4):
            rows.append(("2d", f"Cm alpha^2 = -20, elv3211 x{n}, noise on {label}", "longitudinal",
                         p_(_noise_on, channels, n), alpha2, long_seeds))
    for k in ALPHA2_SIZES:
        rows.append(("2d", f"Cm alpha^2 = {k:g}, elv3211", "longitudinal", p_(_jsbsim, "elv3211", nonlinear={"Cm_alpha2": k}),
                     alpha2, seeds))
    beta3 = {"Cy": [], "Cl": [], "Cn": ["beta**3"]}
    for label, (case, duration, flights) in DETECTION_RECORDS.items():
        extra = {} if duration is None else {"duration": duration}
        for k in DETECTION_SIZES:
            rows.append(("5 (detection)", f"Cn beta^3 = {k:g}, {label}", "lateral",
                         p_(_jsbsim, case, nonlinear={"Cn_beta3": k}, flights=flights, **extra), beta3, seeds))
    for label, (axis, fly) in NO_TERM.items():
        rows.append(("3/4", f"no term, {label}", axis, p_(lambda f, seed: [f(seed)], fly),
                     {c: [] for c in contract_terms(axis)}, seeds))
    return rows


def _noise_on(channels, flights, seed):
    clean = _noise_on_clean()
    return [add_noise(clean, 1.0, 100 * f + seed, channels) for f in range(flights)]


_CLEAN: list = []


def _noise_on_clean():
    if not _CLEAN:
        _CLEAN.append(simulate(preset("elv3211"), "jsbsim", noise_pct=0.0, seed=0, nonlinear={"Cm_alpha2": -20.0}))
    return _CLEAN[0]


def _fourier_task(task) -> tuple:
    """One (row, seed): per setting whether the search keeps exactly the wanted terms, and its seconds."""
    i, seed = task
    _, _, axis, fly, want, _ = _FOURIER_ROWS[i]
    warnings.simplefilter("ignore")
    recs = fly(seed=seed)
    hits, secs = {}, {}
    for label, smoothing in FOURIER_SETTINGS.items():
        result = structure(recs, axis, smoothing=smoothing)
        hits[label], secs[label] = extra_terms(result) == want, result.seconds
    return i, hits, secs


def fourier_part(out: Path, long_seeds, seeds, jobs: int = 1, smoke=False, real=True, only=None) -> str:
    """Part 6: per row of parts 2 to 5 the seeds with exactly the true terms (no term: none) for
    each setting of ``smoothing`` (:data:`FOURIER_SETTINGS`), and the extra terms each keeps on
    the real records; the tasks (row, seed) on ``jobs`` processes; ``only``: those rows alone."""
    import multiprocessing

    _FOURIER_ROWS[:] = [r for r in fourier_rows(long_seeds, seeds, smoke) if only is None or r[1] in only]
    cost = [max([c for word, c in _LONG_ROWS if word in row[1]] + [1]) for row in _FOURIER_ROWS]
    tasks = sorted(((i, s) for i, row in enumerate(_FOURIER_ROWS) for s in row[5]), key=lambda task: -cost[task[0]])
    counts = [dict.fromkeys(FOURIER_SETTINGS, 0) for _ in _FOURIER_ROWS]
    secs = {k: [] for k in FOURIER_SETTINGS}
    t0 = time.perf_counter()
    with multiprocessing.get_context("fork").Pool(jobs) if jobs > 1 else _Serial() as pool:
        for i, hits, sec in pool.imap_unordered(_fourier_task, tasks):
            for k in FOURIER_SETTINGS:
                counts[i][k] += hits[k]
                secs[k].append(sec[k])
    wall = time.perf_counter() - t0
    table = [{"part": part, "row": row, "seeds": len(ss), **counts[i],
              **{f"{k} >= none": "yes" if counts[i][k] >= counts[i]["none (default)"] else "NO"
                 for k in FOURIER_SETTINGS if k.startswith("fourier")}}
             for i, (part, row, _, _, _, ss) in enumerate(_FOURIER_ROWS)]
    timing = "; ".join(f"{k} {np.mean(v):.3f} s" for k, v in secs.items())
    text = ("## The Fourier smoothing: exactly the true terms, by the setting of `smoothing` (1 % noise)\n\n"
            + md(pd.DataFrame(table)) + f"\n\n{len(tasks)} records, {wall:.0f} s wall on {jobs} process(es) "
            f"(2 cores, shared with other helpers); the search's mean seconds per record: {timing}\n")
    settings = {label: {"smoothing": smoothing} for label, smoothing in FOURIER_SETTINGS.items()}
    return text + ("\n" + attas_rules(out, settings, "smoothing") if real else "")


#: Part 7, the search on the reconstructed record: the parts of :func:`fourier_rows` it runs
RECONSTRUCTED_PARTS = ("2", "2b", "3/4", "2c", "2d", "5", "5 (detection)")
_RECON_ROWS: list = []  # as _FOURIER_ROWS
_RECON_CACHE: list = []  # the folder of the reconstructed records


def _reconstructed(row: str, seed: int, recs: list) -> tuple:
    """The records of one (row, seed) reconstructed together (``FlightPathReconstruction``'s
    defaults, as ``flightid reconstruct``) and the seconds it took; cached in _RECON_CACHE."""
    import hashlib
    import pickle

    from flightid import FlightPathReconstruction

    path = _RECON_CACHE[0] / f"{hashlib.sha1(row.encode()).hexdigest()[:12]}_{seed}.pkl"
    if path.exists():
        return pickle.loads(path.read_bytes())
    t0 = time.perf_counter()
    value = (FlightPathReconstruction().fit(recs).records, time.perf_counter() - t0)
    path.write_bytes(pickle.dumps(value))
    return value


def _reconstructed_task(task) -> tuple:
    """One (row, seed): whether the search keeps exactly the wanted terms on the records as
    measured and on the reconstructed ones (None and the reason where they cannot be
    reconstructed), the reconstruction's seconds per record."""
    i, seed = task
    _, row, axis, fly, want, _ = _RECON_ROWS[i]
    warnings.simplefilter("ignore")
    recs = fly(seed=seed)
    measured = extra_terms(structure(recs, axis)) == want
    try:
        corrected, seconds = _reconstructed(row, seed, recs)
    except FlightIDError as exc:
        return i, measured, None, str(exc)
    return i, measured, extra_terms(structure(corrected, axis)) == want, seconds / len(recs)


def reconstructed_part(out: Path, seeds, jobs: int = 1, parts=RECONSTRUCTED_PARTS, smoke=False, real=True) -> str:
    """Part 7: per row of ``parts`` (:func:`fourier_rows`, every row over ``seeds``) the seeds
    with exactly the true terms (no term: none) on the records as measured and on the
    reconstructed ones, and the reconstruction's mean seconds per record; the same on the real
    records (their configs reconstruct them)."""
    import multiprocessing

    _RECON_ROWS[:] = [r for r in fourier_rows(seeds, seeds, smoke) if r[0] in parts]
    _RECON_CACHE[:] = [out / "cache" / "reconstructed"]
    _RECON_CACHE[0].mkdir(parents=True, exist_ok=True)
    cost = [max([c for word, c in _LONG_ROWS if word in row[1]] + [1]) for row in _RECON_ROWS]
    # seed by seed (the longest rows first in each), so that a run cut short has whole seeds
    # in OUT/cache and one with fewer --seeds reads them back
    tasks = sorted(((i, s) for i in range(len(_RECON_ROWS)) for s in seeds), key=lambda task: (task[1], -cost[task[0]]))
    stats = [{"measured": 0, "measured, reconstructed seeds": 0, "reconstructed": 0, "seconds": [], "failed": []}
             for _ in _RECON_ROWS]
    t0 = time.perf_counter()
    with multiprocessing.get_context("fork").Pool(jobs) if jobs > 1 else _Serial() as pool:
        for n, (i, measured, hit, seconds) in enumerate(pool.imap_unordered(_reconstructed_task, tasks), 1):
            print(f"part 7: {n}/{len(tasks)} {_RECON_ROWS[i][1]}: measured {measured}, reconstructed {hit} "
                  f"({time.perf_counter() - t0:.0f} s)", file=sys.stderr, flush=True)
            st = stats[i]
            st["measured"] += measured
            if hit is None:
                st["failed"].append(seconds)
            else:
                st["measured, reconstructed seeds"] += measured
                st["reconstructed"] += hit
                st["seconds"].append(seconds)
    wall = time.perf_counter() - t0
    return reconstructed_text(stats, len(tasks), wall, jobs) + ("\n" + reconstructed_real(out) if real else "")


def reconstructed_text(stats: list, records: int, wall: float, jobs: int) -> str:
    """Part 7's table of the simulated rows: where some seeds cannot be reconstructed, the
    comparison is on those that can (the measured count on them in brackets), and the reasons."""
    table, reasons = [], {}
    for (part, row, *_, ss), st in zip(_RECON_ROWS, stats):
        done = len(st["seconds"])
        for why in st["failed"]:
            reasons.setdefault(why.split(":", 1)[-1].strip(), []).append(row)
        same = st["measured, reconstructed seeds"]
        table.append({"part": part, "row": row, "seeds": len(ss), "exact, measured (default)": st["measured"]
                      if done in (0, len(ss)) else f"{st['measured']} ({same} of the {done} reconstructed)",
                      "exact, reconstructed": "–" if not done else
                      (st["reconstructed"] if done == len(ss) else f"{st['reconstructed']} of {done}"),
                      "reconstructed >= measured": "–" if not done else ("yes" if st["reconstructed"] >= same else "NO"),
                      "reconstruction s per record": "–" if not done else f"{np.mean(st['seconds']):.1f}"})
    notes = "\n".join(f"- not reconstructed ({', '.join(dict.fromkeys(rows))}; {len(rows)} (row, seed) tasks): {why}"
                      for why, rows in reasons.items())
    return ("## The search on the reconstructed record: exactly the true terms (1 % noise)\n\n" + md(pd.DataFrame(table))
            + f"\n\n{notes}\n\n{records} (row, seed) tasks, {wall:.0f} s wall on {jobs} process(es) "
            "(2 cores, shared with other helpers; reconstructions read from OUT/cache where an earlier run made them)\n")


def reconstructed_real(out: Path) -> str:
    """Part 7 on the real records: the extra terms the search keeps on fAttasAilRud1 and
    fAttasElv1 before and after their configs' reconstruction, and its seconds per record."""
    rows = []
    for name, axis, label in (("ailrud1", "lateral", "fAttasAilRud1"), ("elv1", "longitudinal", "fAttasElv1")):
        try:
            res = attas_run(out, name, axis)
        except FlightIDError as exc:
            return f"real records left out: {exc}\n"
        row = {"record": label}
        for key, recs in (("measured", res.measured), ("reconstructed", res.records)):
            found = extra_terms(structure([r for r in recs if r.name.startswith(f"{name}_") or name == "elv1"], axis))
            row[f"extra terms, {key}"] = (f"{sum(map(len, found.values()))}: "
                                          + "; ".join(f"{c} {', '.join(t)}" for c, t in found.items() if t))
        n = len(res.measured)
        row["reconstruction s per record"] = (f"{res.timings.get('reconstruction', float('nan')) / n:.1f} "
                                              + (f"({n} records reconstructed together)" if n > 1 else "(1 record)"))
        rows.append(row)
    return "### The real records: the extra terms kept, as measured and reconstructed\n\n" + md(pd.DataFrame(rows)) + "\n"


class _Serial:
    """A stand-in for a one-process pool (imap_unordered in this process)."""

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    @staticmethod
    def imap_unordered(fn, tasks):
        return map(fn, tasks)


#: the rows of the quasi-steady stall (``--part stall-rows``): part 2b's generator flown with the
#: 5 deg pull and the no-term records of parts 3, 4 and 6
STALL_GENERATORS = ("JSBSim, CD de^2 (qstall, 5 deg pull, stall off)",)
STALL_NO_TERM = ("JSBSim longitudinal qstall (stall off, 45 s)", "JSBSim longitudinal qstall, 5 deg pull (stall off, 45 s)")


def stall_rows(out: Path, seeds, jobs: int = 1, smoke: bool = False) -> str:
    """The quasi-steady stall's rows of parts 2b, 3, 4 and 6 alone (the same functions as the
    whole run; ``smoke``: two seeds, parts 2b and 3)."""
    parts = [longitudinal_part(seeds, STALL_GENERATORS),
             "## No extra term to find: the JSBSim ATTAS as it is (1 % noise)\n\n"
             + md(invention(seeds, INVENTION_CASES[3:]))]
    if not smoke:
        parts.append(rules_part(out, seeds, [], STALL_NO_TERM, real=False))
        parts.append(fourier_part(out, range(1, 3 * len(seeds) + 1), seeds, jobs, real=False,
                                  only=STALL_GENERATORS + tuple(f"no term, {x}" for x in STALL_NO_TERM)))
    return "\n\n".join(parts) + "\n"


def speed_check() -> str:
    """The search on a 50-term pool of 3000 samples (a synthetic regression), and the whole
    ``structure`` with 50 candidates searched per coefficient, timed."""
    from flightid.estimators.stepwise import search

    rng = np.random.default_rng(0)
    A = rng.standard_normal((3000, 50))
    y = A[:, :6] @ np.linspace(1, 2, 6) + 0.5 * A[:, 6] * A[:, 7] + 0.1 * rng.standard_normal(3000)
    t0 = time.perf_counter()
    steps = search(A, y, [f"x{i}" for i in range(50)], 4.0, 4.0)
    line = f"50-term pool, 3000 samples: the search alone {len(steps) - 1} steps in {time.perf_counter() - t0:.3f} s"
    rec = simulate(preset("case5"), "lateral", noise_pct=1.0, seed=1, duration=120.0, nonlinear={"Cn_beta3": -40.0})
    # the 3-DOF record's constant alpha and Mach leave 18 default candidates out: 25 user terms make 50 searched
    extra = ["beta*abs(p)", "beta*abs(r)", "p*abs(beta)", "r*abs(beta)", "da*abs(beta)", "beta**2*p", "beta**2*r",
             "beta**2*da", "beta**2*dr", "p**2*beta", "r**2*beta", "p**2*r", "r**2*p", "beta*p*r", "beta*p*da",
             "beta*r*dr", "p**2*da", "r**2*dr", "beta**4", "p**4", "r**4", "p*r*da", "beta*abs(da)", "p*abs(r)",
             "r*abs(p)"]
    times = []
    for _ in range(3):
        wall, cpu = time.perf_counter(), time.process_time()
        result = structure(rec, "lateral", terms=extra)
        times.append((time.perf_counter() - wall, time.process_time() - cpu))
    searched = sorted({len(result.pool) - len(s.excluded) for s in result.coefficients.values()})
    return (f"{line}; the whole `structure` (term columns, screening, three searches and refits) on the 43 default "
            f"lateral candidates and {len(extra)} user terms ({len(result.pool)}, of which "
            f"{'/'.join(map(str, searched))} searched per coefficient: the others not excited), {result.samples} samples of a 3-DOF case 5 "
            f"of 120 s: wall {', '.join(f'{w:.2f}' for w, _ in times)} s, CPU {', '.join(f'{c:.2f}' for _, c in times)} s "
            "(three runs; 2 cores, shared with other helpers)")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-o", "--output", required=True, help="output folder")
    ap.add_argument("--seeds", type=int, default=10, help="noise seeds per generator (default 10)")
    ap.add_argument("--smoke", action="store_true", help="two seeds of one generator per part, two rules, one term size: that it runs")
    ap.add_argument("--part", choices=("all", "fourier", "stall-rows", "reconstructed"), default="all",
                    help="all parts (default); only part 6, the Fourier smoothing against the other settings; "
                         "only the quasi-steady stall rows of parts 2b, 3, 4 and 6; or only part 7, the search on "
                         "the reconstructed record")
    ap.add_argument("--jobs", type=int, default=1, help="processes for parts 6 and 7 (default 1)")
    args = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    gens = ["3-DOF"] if args.smoke else list(GENERATORS)
    if args.smoke:
        RULES.pop("PSE, linear-model residual variance")
        RULES.pop("PSE, full-pool residual variance")
        RULES.pop("PSE, flow angles smoothed")
        RULES.pop("PSE, every noisy motion channel smoothed")
    seeds = range(1, 3) if args.smoke else range(1, args.seeds + 1)
    if args.part == "fourier":
        long_seeds = range(1, 2) if args.smoke else range(1, 3 * len(seeds) + 1)
        text = fourier_part(out, long_seeds, seeds, args.jobs, args.smoke, real=not args.smoke)
        (out / "summary.md").write_text(text)
        print(text)
        return 0
    if args.part in ("stall-rows", "reconstructed"):
        text = (stall_rows(out, seeds, args.jobs, args.smoke) if args.part == "stall-rows"
                else reconstructed_part(out, range(1, 2) if args.smoke else seeds, args.jobs, smoke=args.smoke,
                                        real=not args.smoke))
        (out / "summary.md").write_text(text)
        print(text)
        return 0
    parts = ["## Recovery of a known lateral term over noise seeds (1 % noise; case 5, the product on msine_ar)"]
    for g in gens:
        table, t = recovery(g, seeds)
        rate = int(table["exactly the true ones"].sum())
        within, within_oem = int(table["ls within 3 std"].sum()), int(table["oem within 3 std"].sum())
        parts += [f"### {g}: {GENERATORS[g][1]}", md(table),
                  f"{g}: exactly the true terms in {rate} of {len(table)} seeds; every refit derivative within "
                  f"3 std in {within} of {len(table)} (ls on the chosen model), {within_oem} of {len(table)} (oem on "
                  f"it); search {t['mean_s']:.2f} s mean, {t['max_s']:.2f} s max"]
    parts.append(speed_check())
    if not args.smoke:
        parts.append(longitudinal_part(seeds))
        parts.append(longitudinal_length_part(seeds))
        parts.append(alpha2_noise_part(range(1, 3 * len(seeds) + 1)))
        parts.append(alpha2_size_part(seeds))
        parts.append(detection_part(seeds))
        parts += ["## No extra term to find: the JSBSim ATTAS as it is (1 % noise)", md(invention(seeds))]
        parts.insert(0, attas_part(out))
        parts.append(rules_part(out, seeds, gens))
        parts.append(smoothing_part(range(1, 3 * len(seeds) + 1), range(1, len(seeds) + 1)))
        parts.append(fourier_part(out, range(1, 3 * len(seeds) + 1), seeds, args.jobs))
        parts.append(reconstructed_part(out, seeds, args.jobs))
    else:
        parts.append(longitudinal_part(seeds, ("independent, Cm alpha^2",)))
        parts.append(alpha2_noise_part(seeds, flights=(1,)))
        parts.append(alpha2_size_part(seeds, (-20.0,)))
        parts.append(detection_part(seeds, ("case5, 20 s",), (-60.0,)))
        parts.append(rules_part(out, seeds, gens, ("3-DOF lateral (case5)",), real=False))
        parts.append(smoothing_part(range(1, 2), range(0), SMOOTHING_ROWS[1:2]))
        parts.append(fourier_part(out, range(1, 2), seeds, args.jobs, smoke=True, real=False))
        parts.append(reconstructed_part(out, range(1, 2), args.jobs, smoke=True, real=False))
    text = "\n\n".join(parts) + "\n"
    (out / "summary.md").write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
