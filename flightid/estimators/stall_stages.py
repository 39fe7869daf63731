"""Output error's (and filter error's) flown stall model in two stages: the coefficient form gives
the separation's shape, the flown model refines the rest (and :class:`TwoStageStall`, the stall
forms' part of the estimator: its options and the choice of form).

Stage 1 is the stall model fitted to the measured coefficients (:mod:`.stall_fit`, FVSysID test
case 27's form) on the whole records: it reads the separation's shape (a1, alpha*, tau1, tau2)
from the lift curve's bend at the top of the flown alpha range, at every sample, without
integrating the motion. Stage 2 is the flown model (output error on V, alpha, q, theta, ...)
started there. Where a record's stabiliser ``ih`` moves (a pilot's trim during a slow
deceleration), by default both stages take it as an input (CL_ih ih and Cm_ih ih; test case 27
has no stabiliser term) and stage 2 flies the whole records; with ``stabiliser="cut"`` stage 2
flies each record's stretch of steady stabiliser (:func:`~flightid.records.steady.
steady_stabiliser`), the model without ih, and the coefficient form keeps the whole records.

The rule that chooses what stage 2 estimates: a separation parameter is freed only where the
flown record determines it, i.e. where its flown bound (the std output error would report, at
stage 1's values) is at most :data:`DETERMINED` of its stage-1 value (a relative bound of 10 %,
the usual mark of a well-determined parameter); otherwise it is held at stage 1's value and
reported with stage 1's std (``"held": "stage 1"``): it is an estimate, of the coefficient form.
The stabiliser's lift CL_ih goes by the same rule (:data:`RULED`). (Stage 1's own std is no
yardstick for the flown one: as equation error it leaves out the bias that noise on the measured
alpha gives the separation's parameters.) A flight that only reaches the stall's onset (the
separation point stays near 1) leaves the flown likelihood nearly flat in these four, with the
stabiliser an input or without: freed, they become a crutch for the few samples at the top (a
step-like separation with a lag of seconds, trading with the lift derivatives), which lowers the
cost without determining them, whether or not the iteration converges; that is why "auto" holds
what the flown bound does not determine. ``OutputError(separation="free")`` fits all of them in
one stage, from the equation-error start; ``"held"`` holds the four whatever the bounds.

Filter error's stage 2 is its own fit (the filter, and its test against output error). Where
that fit keeps process noise, the rule is applied once more with the bounds filter error gives
there (:func:`held_by_the_filter`): output error's flown bound is the bound without a filter, and
process noise the model does not have widens it, so it would hold what the filter determines.
"""

from __future__ import annotations

import numpy as np

from ..base import check_choice, check_number
from ..errors import FlightIDError
from ..records.channels import STABILISER_DERIVATIVES, STALL_PARAMETERS
from ..records.steady import check_stabiliser, steady_stabiliser
from .axis_fit import AxisFit
from .stall_fit import fit_stall_coefficients

#: The separation's parameters stage 2 frees or holds by the rule (x_a1, x_alpha_star, x_tau1, x_tau2).
SHAPE = tuple(p for p in STALL_PARAMETERS if p.startswith("x_"))
#: ... and the stabiliser's lift, where ih is an input (CL_ih: a small share of CL, one trim step
#: against de and alpha; Cm_ih, the moment the elevator's counter-move shows, is always free).
RULED = SHAPE + ("CL_ih",)
#: The largest flown bound, as a share of the stage-1 value, of a parameter stage 2 frees.
DETERMINED = 0.1
#: The coefficients as outputs (``OutputError(outputs=)``): the stall model's test-case-27 form (:mod:`.stall_fit`).
COEFFICIENT_OUTPUTS = ("CL", "CD", "Cm")
#: How the estimator chooses between the stages (``OutputError(separation=)``).
SEPARATION_CHOICES = ("auto", "held", "free")
#: What the flown stage does with a moving stabiliser (``OutputError(stabiliser=)``).
STABILISER_CHOICES = ("input", "cut")


class TwoStageStall:
    """Output error's stall forms (a base of :class:`~flightid.estimators.output_error.OutputError`,
    and so of filter error):
    the coefficients as outputs (test case 27's form), and the options of the flown fit's two stages.

    Parameters
    ----------
    separation : with a stall model (kirchhoff), how the flown fit gets the separation's shape:
        "auto" (default): two stages, the coefficient form on the whole records first, then the
        flown model from its values, each of x_a1, x_alpha_star, x_tau1, x_tau2 freed only where
        its flown bound is at most 10 % of its value, else held at the coefficient form's value
        with its std (``"held": "stage 1"``; CL_ih, where the stabiliser is an input, by the same
        rule); "held": the four always held; "free": one stage, all free from the equation-error
        start.
    stabiliser_band : with a stall model, the band (rad) a record's stabiliser ``ih`` moves
        beyond where the flown stage treats it (``stabiliser``); None (on the command line a
        band the stabiliser never leaves, e.g. 1): never, the whole records flown without it.
    stabiliser : with a stall model and a record whose ``ih`` leaves ``stabiliser_band``:
        "input" (default): ih is an input of the flown model (CL_ih ih and Cm_ih ih added to CL
        and Cm, ih in rad, trailing edge down positive) and the records are flown whole; "cut":
        each record is flown only over its longest stretch with ih within the band
        (:func:`~flightid.records.steady.steady_stabiliser`), the model without ih.
    """

    def _check_stall_options(self) -> None:
        check_choice("separation", self.separation, SEPARATION_CHOICES)
        check_choice("stabiliser", self.stabiliser, STABILISER_CHOICES)
        if self.stabiliser_band is not None:
            check_number("stabiliser_band", self.stabiliser_band, 0.0, low_open=True)

    def _flown_model(self, model, recs):
        """The stall ``model`` with the stabiliser an input where asked and some record's ih moves
        (an ih beyond any trim travel refused: :func:`~flightid.records.steady.check_stabiliser`)."""
        if not getattr(model, "hysteresis", None) or self.stabiliser != "input":
            return model
        if not any(steady_stabiliser(r, self.stabiliser_band)[1] for r in recs):
            return model
        for r in recs:
            check_stabiliser(r)
        return model.with_stabiliser()

    def _stall_bounds(self, model, recs, values: dict, fix: dict, diagnostics: dict) -> dict | None:
        """The bounds stage 2's rule is applied with again after a fit (:func:`held_by_the_filter`);
        None: output error's rule stands (its flown bound at stage 1's values is its own)."""
        return None

    def _two_stages(self, model) -> bool:
        """Whether the axis ``model`` is fitted in two stages: a stall model, by oem or fem, not "free"."""
        return bool(getattr(model, "hysteresis", None)) and self.method in ("oem", "fem") and self.separation != "free"

    def _coefficient_outputs(self, model) -> bool:
        """Whether the outputs asked are the coefficients (test case 27's form), for a stall model only."""
        asked = [] if self.outputs is None or self.outputs == "auto" else list(self.outputs)
        coefficients = [o for o in asked if o in COEFFICIENT_OUTPUTS]
        if not coefficients or model.name != "longitudinal":  # the lateral axis matches its own outputs
            return False
        if self.method != "oem":
            raise FlightIDError("outputs CL, CD, Cm (the coefficients as outputs, FVSysID test case 27's form) are "
                                "output error's (--method oem): filter error flies the motion")
        if len(coefficients) != len(asked) or not getattr(model, "hysteresis", None):
            raise FlightIDError("outputs CL, CD, Cm (the coefficients as outputs, FVSysID test case 27's form) go "
                                "alone and with a model declaring the Kirchhoff state (--model kirchhoff)")
        return True


def stage_one(estimator, model, recs, fix: dict, start: dict | None) -> dict:
    """The coefficient form on the whole records (:func:`~.stall_fit.fit_stall_coefficients`).
    Where the flown ``model`` takes the stabiliser, the same form with ih follows, the separation's
    shape held at the first's (test case 27's form reads it from CL's bend; with ih's one trim
    step beside it, a step-like separation with a lag of seconds may serve Cm instead): it gives
    CL_ih, Cm_ih and the other linear parameters, the shape keeping the first's values and stds."""
    cr, plain = estimator.colored_residual_correction, model.without_stabiliser()
    first = fit_stall_coefficients(recs, plain, start, cr,
                                   fix={k: v for k, v in fix.items() if k in plain.form_parameters})
    if not model.stabiliser:
        return first
    shape = {p: first["parameters"][p] for p in SHAPE}
    values = {**{p: v["value"] for p, v in first["parameters"].items()}, **dict.fromkeys(STABILISER_DERIVATIVES, 0.0)}
    second = fit_stall_coefficients(recs, model, values, cr, fix={
        **{k: v for k, v in fix.items() if k in model.form_parameters}, **{p: v["value"] for p, v in shape.items()}})
    second["parameters"].update(shape)
    second["iterations"] += first["iterations"]
    return second


def flown_records(recs, band) -> tuple[list, list]:
    """Each record cut to its steady stabiliser, and the notes of those cut."""
    cut = [steady_stabiliser(r, band) for r in recs]
    return [r for r, _ in cut], [{"record": r.name, **note} for r, (_, note) in zip(recs, cut) if note]


def flown_start(estimator, model, recs, start: dict, fix: dict) -> tuple[dict, dict, str | None]:
    """Stage 2's start values, {parameter: std} output error would report there (its setup at
    those values, no iteration), and a note where they are not stage 1's: where the flown model
    diverges at stage 1's values, the separated share's CD_sep and Cm_sep start from zero (in a
    flight reaching only the stall's onset they trade with the separation's shape and may be large)."""
    note = None
    for values in (start, {**start, "CD_sep": 0.0, "Cm_sep": 0.0}):
        probe = one_stage(estimator, start=values, fix=fix, jackknife_blocks=0)
        try:
            setup = probe._prepare(model, recs, "linear")
        except FlightIDError as exc:
            if values is not start:
                raise FlightIDError(f"stall fit: {exc} (stage 2, at the coefficient form's values and again with "
                                    "CD_sep and Cm_sep at zero); a record that does not reach the stall, or too "
                                    "short a stretch of steady stabiliser, may not hold the stall model") from None
            note = (f"the flown model diverges at stage 1's values (CD_sep {start['CD_sep']:.3g}, Cm_sep "
                    f"{start['Cm_sep']:.3g}): stage 2 starts CD_sep and Cm_sep from zero")
            continue
        acc = probe._accuracy(setup, setup.theta)
        bounds = {n: float(acc["std_used"][i]) for i, n in enumerate(setup.names) if n in RULED and setup.free[i]}
        return values, bounds, note


def held_by_rule(choice: str, first: dict, bounds: dict) -> dict:
    """{parameter: why} of the separation's parameters stage 2 holds (the module docstring)."""
    held = {}
    for p in (p for p in RULED if p in first):
        s1, s2, value = first[p].get("std"), bounds.get(p), abs(first[p]["value"])
        if first[p].get("fixed") or s1 is None:
            continue
        if choice == "held" and p in SHAPE:
            held[p] = "held as asked (separation='held')"
        elif s2 is None or not np.isfinite(s2):
            held[p] = "the flown record gives it no finite bound"
        elif s2 > DETERMINED * value:
            held[p] = (f"the flown record does not determine it: flown bound {s2:.3g} is {s2 / max(value, 1e-300):.0%} "
                       f"of its value {first[p]['value']:.4g} (freed at {DETERMINED:.0%} or less)")
    return held


def held_by_the_filter(estimator, model, recs, first: dict, start: dict, fix: dict, held: dict,
                       fitted: tuple) -> tuple:
    """(held, fit, the filter's rule) after stage 2's ``fitted`` (parameters, fit, warnings,
    diagnostics) from ``start`` with ``held`` held. Where that fit is a filter's (filter error kept process
    noise), the rule is applied again with the bounds filter error gives there, its process noise
    and innovations' covariance kept and the held parameters free
    (:meth:`~flightid.estimators.filter_error.FilterError._stall_bounds`): the flown bound of
    output error at stage 1's values is the bound without the filter, which process noise widens,
    and so it would hold what the filter determines. Stage 2 is fitted again with those the filter
    determines freed, from the same ``start`` (the model without the filter may diverge at a
    filter's values), by filter error alone (the first fit's test kept process noise), and kept
    where it converges. The rule: {"bounds", "freed", "kept"} (bounds None: the filter infeasible
    or diverging on a record at stage 2's values, the first rule standing); None for output
    error's fit or a fit without process noise."""
    if not held or not filter_kept(fitted[3]):
        return held, fitted, None
    bounds = estimator._stall_bounds(model, recs, {p: v["value"] for p, v in fitted[0].items()}, fix, fitted[3])
    if bounds is None:
        return held, fitted, {"bounds": None, "freed": [], "kept": "stage 2 as fitted: no filter at its values "
                                                                   "(infeasible or diverging on a record)"}
    still = held_by_rule(estimator.separation, first, bounds)
    rule = {"bounds": bounds, "freed": [p for p in held if p not in still], "kept": "stage 2 as fitted"}
    if not rule["freed"]:
        return held, fitted, rule
    again = one_stage(estimator, start=start, fix={**fix, **{p: start[p] for p in still}})._fit_filter(model, recs)
    if not again[3]["converged"]:
        rule["kept"] = "stage 2 as fitted: the fit with the freed ones did not converge"
        fitted[2].append(f"longitudinal: filter error's bounds determine {', '.join(rule['freed'])}, but the fit "
                         "with them freed did not converge: held as output error's rule holds them")
        return held, fitted, rule
    again[3]["process_noise"]["test"] = {**fitted[3]["process_noise"]["test"],
                                         "of": f"stage 2 with {', '.join(held)} held (the fit before the filter's rule)"}
    rule["kept"] = "the fit with the freed ones"
    return still, again, rule


def filter_kept(diagnostics: dict) -> bool:
    """Whether a fit's ``diagnostics`` are of a filter: filter error's process noise kept by its test."""
    return bool(((diagnostics.get("process_noise") or {}).get("test") or {}).get("significant"))


def with_stabiliser_sense(fit: AxisFit, model) -> AxisFit:
    """``fit`` with a warning where its Cm_ih is positive beyond 2 std: a stabiliser whose
    trailing edge goes down (positive ih, as de) pitches the nose down, so Cm_ih < 0 (an ih of the
    wrong sign, most likely)."""
    v = fit.parameters.get("Cm_ih") if getattr(model, "stabiliser", False) else None
    if v and v.get("std") and v["value"] > 2.0 * v["std"]:
        fit.warnings.append(f"longitudinal: Cm_ih = {v['value']:+.3g} +- {v['std']:.2g} is positive: a stabiliser's "
                            "trailing edge down (positive ih, as de) pitches the nose down (Cm_ih < 0); check the "
                            "sign of the record's ih (docs/CONVENTIONS.md)")
    return fit


def one_stage(estimator, **options):
    """A copy of the OutputError ``estimator`` with ``options`` replaced, fitting in one stage."""
    return type(estimator)(**{**estimator.get_params(), **options, "separation": "free"})


def fit_two_stage(estimator, model, recs, fix: dict, coefficient_start: dict | None, segment) -> AxisFit:
    """The stall axis by the two stages (the module docstring). ``estimator``: the OutputError
    (its options), ``fix`` its checked fixed values, ``coefficient_start`` stage 1's given start
    values; ``segment(records)``: the records in its segments."""
    model = estimator._flown_model(model, recs)
    first = stage_one(estimator, model, recs, fix, coefficient_start)
    start = {p: v["value"] for p, v in first["parameters"].items()}
    flown, windows = (recs, []) if model.stabiliser else flown_records(recs, estimator.stabiliser_band)
    flown = segment(flown)
    start, bounds, note = flown_start(estimator, model, flown, start, fix)
    held = held_by_rule(estimator.separation, first["parameters"], bounds)
    second = one_stage(estimator, start=start, fix={**fix, **{p: start[p] for p in held}})
    held, (params, fit, warnings, diagnostics), filtered = held_by_the_filter(
        estimator, model, flown, first["parameters"], start, fix, held, second._fit_model(model, flown))
    for p, why in held.items():
        s1 = first["parameters"][p]
        params[p] = {"value": s1["value"], "std": s1["std"], "held": "stage 1", "why": why}
    for p in held:
        diagnostics.get("fixed", {}).pop(p, None)
    if "fixed" in diagnostics and not diagnostics["fixed"]:
        del diagnostics["fixed"]
    if held:
        warnings.append(f"longitudinal: {', '.join(held)} held at the coefficient form's values (stage 1), with "
                        "its stds (equation error's: they leave out the bias noise on alpha gives them): the flown "
                        "record does not determine them")
    warnings += [f"{w['record']}: {w['why']}" for w in windows] + ([f"longitudinal: {note}"] if note else [])
    diagnostics["stall_stages"] = {
        "rule": "stage 1 the coefficient form (whole records), stage 2 the flown model from its values; a "
                f"separation parameter freed only where its flown bound at stage 1's values is at most "
                f"{DETERMINED:.0%} of its value (filter error keeping process noise: again with its own bounds)",
        "choice": estimator.separation, "held": held, "flown_bounds": bounds, "windows": windows, "start_note": note,
        **({"filter_rule": filtered} if filtered is not None else {}),
        "stabiliser": "an input (CL_ih, Cm_ih), the records flown whole" if model.stabiliser else
                      "no input" + (", each record flown over its steady stabiliser" if windows else ""),
        "stage1": {"parameters": first["parameters"], "fit": first["fit"], "iterations": first["iterations"],
                   "separation_min": [float(np.min(x)) for x in first["x"]]}}
    return with_stabiliser_sense(AxisFit(params, fit, warnings, diagnostics), model)
