"""The contract's channel tables: the channels and their units, the lateral and longitudinal
parameter names, the plausible magnitudes of angles and rates, and the channels each stage needs."""

import re

LATERAL_COEFFICIENTS = ("Cy", "Cl", "Cn")
LATERAL_REGRESSORS = ("beta", "p", "r", "da", "dr")  # the derivative names, in table order
LATERAL_PARAMETERS = tuple(f"{c}_{x}" for c in LATERAL_COEFFICIENTS for x in ("0",) + LATERAL_REGRESSORS)

#: The longitudinal models of CONVENTIONS.md: coefficient -> its regressors (q means
#: q cbar/(2V), alpha2 alpha^2); Cm_alphadot (alphadot cbar/(2V)) is the optional extra.
LONGITUDINAL_MODELS = {"CL": ("alpha", "q", "de"), "CD": ("alpha", "alpha2", "de"), "Cm": ("alpha", "q", "de")}
LONGITUDINAL_COEFFICIENTS = tuple(LONGITUDINAL_MODELS)
LONGITUDINAL_PARAMETERS = tuple(f"{c}_{x}" for c, xs in LONGITUDINAL_MODELS.items() for x in ("0",) + xs)
#: Regressors a longitudinal model may add (CONVENTIONS.md "Longitudinal": Cm_alphadot).
LONGITUDINAL_OPTIONAL = {"Cm": ("alphadot",)}
#: Every parameter name an estimate may carry, axis by axis in table order (the optional ones
#: after their coefficient's model terms).
KNOWN_PARAMETERS = LATERAL_PARAMETERS + tuple(
    f"{c}_{x}" for c, xs in LONGITUDINAL_MODELS.items() for x in ("0",) + xs + LONGITUDINAL_OPTIONAL.get(c, ()))
#: The parameter of a model file's term (docs/guide.md "Model structure"): a coefficient and a
#: product of integer powers of the term variables and their absolute values, e.g.
#: ``Cn_beta**3``, ``Cy_beta*abs(beta)``. Only its spelling is checked here; the term itself
#: when a model is built from it (:mod:`flightid.models.terms`).
_FACTOR = r"(?:(?:beta|p|r|da|dr|alpha|q|de|mach)|abs\((?:beta|p|r|da|dr|alpha|q|de|mach)\))(?:\*\*[1-4])?"
TERM_PARAMETER = re.compile(rf"^(?:Cy|Cl|Cn|CL|CD|Cm)_{_FACTOR}(?:\*{_FACTOR})*$")
#: The parameters Kirchhoff's stall model (flightid.models.kirchhoff) adds to the longitudinal
#: ones: the separated share's drag and pitching moment, and the separation point x's own.
STALL_PARAMETERS = ("CD_sep", "Cm_sep", "x_a1", "x_alpha_star", "x_tau1", "x_tau2")
#: The stabiliser's derivatives the stall model's flown fit adds where a record's ``ih`` moves
#: (CL and Cm per rad of ih; flightid.models.kirchhoff.KirchhoffAxis.with_stabiliser).
STABILISER_DERIVATIVES = ("CL_ih", "Cm_ih")

#: Every channel the contract knows, with its unit.
CHANNELS = {
    "t": "s", "V": "m/s", "alpha": "rad", "beta": "rad", "p": "rad/s", "q": "rad/s",
    "r": "rad/s", "pdot": "rad/s^2", "qdot": "rad/s^2", "rdot": "rad/s^2", "phi": "rad",
    "theta": "rad", "psi": "rad", "ax": "m/s^2", "ay": "m/s^2", "az": "m/s^2", "da": "rad",
    "dr": "rad", "de": "rad", "rho": "kg/m^3", "qbar": "Pa", "h": "m", "Cy": "-", "Cl": "-",
    "Cn": "-", "thrust": "N", "CL": "-", "CD": "-", "Cm": "-", "ih": "rad",
}

#: Columns flightid's importers (mach), the reconstruction (its smoothed CG states, ``*_s``) or a
#: simulated stall (the separation point ``x``, a truth: 1 attached, 0 separated) also write,
#: which no stage uses: read without a warning.
OTHER_KNOWN_COLUMNS = {
    "mach": "-", "x": "-",
    "u_s": "m/s", "v_s": "m/s", "w_s": "m/s", "V_s": "m/s", "alpha_s": "rad", "beta_s": "rad",
    "phi_s": "rad", "theta_s": "rad", "psi_s": "rad", "h_s": "m",
}

#: Largest magnitude that is still plausible in radians (rad/s for the rates); a channel
#: beyond it almost certainly carries degrees.
PLAUSIBLE_RADIANS = {
    "alpha": 1.0, "beta": 1.0, "phi": 3.5, "theta": 1.7, "p": 4.0, "q": 4.0, "r": 4.0,
    "da": 0.8, "dr": 0.8, "de": 0.8,
}

#: Largest magnitude that is still plausible in degrees (deg/s for the rates): a channel beyond
#: its radian limit but within this one probably carries degrees; beyond both it is implausible.
PLAUSIBLE_DEGREES = {
    "alpha": 180.0, "beta": 180.0, "phi": 180.0, "theta": 90.0, "p": 400.0, "q": 400.0, "r": 400.0,
    "da": 90.0, "dr": 90.0, "de": 90.0,
}


#: Channels each stage needs. ``qbar`` is derived from rho and V when absent.
STAGE_CHANNELS = {
    "coefficients": ("t", "V", "p", "r", "ay"),
    "regressors": ("t", "V", "beta", "p", "r", "da", "dr"),
    "ls": ("t", "V", "beta", "p", "r", "da", "dr"),
    "delta": ("t", "V", "beta", "p", "r", "da", "dr"),
    "oem": ("t", "V", "beta", "p", "r", "phi", "da", "dr"),
    "reconstruct": ("t", "V", "alpha", "beta", "p", "q", "r", "phi", "theta", "ax", "ay", "az"),
    "longitudinal coefficients": ("t", "V", "alpha", "q", "ax", "az"),
    "longitudinal regressors": ("t", "V", "alpha", "q", "de"),
    "ls longitudinal": ("t", "V", "alpha", "q", "de"),
    "oem longitudinal": ("t", "V", "alpha", "q", "theta", "de"),
}

#: Stages of the longitudinal axis: they need the mean chord (Cm, q cbar/(2V)).
LONGITUDINAL_STAGES = ("longitudinal coefficients", "longitudinal regressors", "ls longitudinal", "oem longitudinal")

MIN_SAMPLES = 20
