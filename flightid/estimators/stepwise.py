"""Stepwise regression: which terms each coefficient's model needs (SIDPAC's ``swr``).

Per coefficient of an axis a pool of candidate terms (:func:`candidate_pool`: the contract's
linear regressors, their squares, pairwise products, ``x*abs(x)`` and cubes, the angle-of-attack
products ``alpha*x`` on the lateral axis, ``beta**2`` on the longitudinal one, the Mach number
and its products ``x*mach`` (Mach a derived variable: :func:`flightid.coefficients.mach_of`),
on the longitudinal axis the stabiliser ``ih`` where the records' ih moves (it passes the rule
every candidate passes, :func:`stabiliser_candidates`: a trim during the record), and any
expressions the user adds) is searched by forward selection and backward elimination with
partial F statistics (Morelli & Klein, ch. 5): at each step the candidate of largest partial
F enters if its F is at least ``f_in``, then the model term of smallest partial F leaves if
its F is below ``f_out``; the search ends when neither happens. Along the way the predicted
squared error ``PSE = SSE/N + sigma_max^2 p / N`` (``sigma_max^2`` the variance of the
measured coefficient about its mean, p the number of parameters with the intercept) is
recorded, and the model kept is the one of minimum PSE: a term must lower the mean squared
residual by more than ``sigma_max^2 / N`` to be kept, which is what stops the partial F,
inflated by the coloured equation-error residuals, from admitting terms that are noise.

Two other rules are options. ``pse_variance`` sets the ``sigma_max^2`` of the PSE: "total"
(the default, as above), "linear" (the residual variance of the start model: with ``keep``
"linear" the contract's linear model) or "pool" (the residual variance of the fit on every
usable candidate); both are upper bounds on the variance of the model-fit error smaller than
the total variance, so the penalty per term is smaller and smaller terms are kept.
``criterion="f_test"`` keeps the search's last model instead of the PSE's minimum, the search
run with both thresholds set by the F distribution at ``level`` on the effective sample size
``N_eff = N (1 - rho) / (1 + rho)`` (rho the lag-1 autocorrelation of the residual of the fit
on every usable candidate, its AR(1) estimate): a partial F computed on N coloured samples is
about N / N_eff times one on N_eff independent ones, so the threshold is
``F_level(1, N_eff - p) N / N_eff`` (``f_in`` and ``f_out`` are then not used).

The kept model is refitted by least squares with the standard errors of
:mod:`.least_squares` (the wider of the plain and the coloured-residual corrected one) and
the collinearity of its regressors (variance inflation factors, the condition number of their
correlation matrix). Candidates that do not vary, or are the same as a simpler candidate up
to a factor, or the same as the constant (a candidate whose |correlation| with the intercept's
column of ones is above ``SAME_CORRELATION``: a Mach number that varies by less than about
1.4 % of its mean, not excited by the record), are left out of the search and listed with the reason. With
``smoothing="fourier-exchange"`` the search (on the Fourier-smoothed flow angles) chooses the
terms, then the measured channels correct them: Miller's replacement step swaps each non-linear
term for the same variables' power that fits them better (:func:`exchange_terms`), and backward
elimination drops what does not lower their PSE (:func:`eliminate_terms`). The chosen structure is
a model file (:mod:`flightid.models.model_file`) that ls, oem, fem and validate take.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..coefficients import AXIS_COEFFICIENTS, stacked_tables
from ..errors import FlightIDError
from ..models.model_file import ModelSpec, contract_terms
from ..models.terms import VARIABLES, parse_term, term_columns, term_slopes
from ..records import record_list
from ..base import Estimator, _plain, check_choice, check_number
from .least_squares import colored_covariance, ordinary_least_squares
from .fourier_smoother import smooth_fourier
from .smoothers import channel_noise, smooth_savgol

#: Default partial-F thresholds to enter and to leave the model (Morelli & Klein's F = 4:
#: about the 95 % point of F(1, N) for any N above 20).
F_IN, F_OUT = 4.0, 4.0
#: |correlation| above which a candidate counts as the same as a simpler one.
SAME_CORRELATION = 0.9999
#: Relative variance below which a candidate counts as not varying.
MIN_RELATIVE_STD = 1e-9
#: The measured motion channels the candidate terms are built from, which ``smoothing`` may
#: smooth (the controls are commanded, the Mach number's airspeed barely noisy).
MOTION_CHANNELS = ("alpha", "beta", "p", "q", "r")
#: The flow angles among them (vane measurements, where noise is largest beside the motion).
FLOW_ANGLES = ("alpha", "beta")
#: A channel is smoothed ("angles", "auto") only where what the smoothing takes out of it has an
#: rms of at most this many times its white noise's std: a 0.4 s Savitzky-Golay takes out most
#: of white noise and nothing of a slow signal, so more than this is signal cut (a departure's
#: fast sideslip), and the channel is left as measured.
SMOOTHING_REMOVES_AT_MOST = 1.5
#: The choices of ``smoothing``.
SMOOTHING = ("angles", "auto", "savgol", "fourier", "fourier-exchange", "fourier-motion", "none")
#: The channels each choice may smooth, and whether by the global Fourier smoother.
_SMOOTHED = {"angles": (FLOW_ANGLES, False), "auto": (MOTION_CHANNELS, False), "savgol": (MOTION_CHANNELS, False),
             "fourier": (FLOW_ANGLES, True), "fourier-exchange": (FLOW_ANGLES, True),
             "fourier-motion": (MOTION_CHANNELS, True)}
#: The choices of ``smoothing`` whose kept terms then go through :func:`exchange_terms`.
EXCHANGE = ("fourier-exchange",)
#: The linear regressors the pools are built from.
_LINEAR = {"lateral": ("beta", "p", "r", "da", "dr"), "longitudinal": ("alpha", "q", "de")}


def candidate_pool(axis: str, extra=()) -> list[str]:
    """The default candidates of ``axis`` (canonical names, simplest first), then ``extra``."""
    lin = _LINEAR[axis]
    pool = list(lin) + [f"{x}**2" for x in lin]
    pool += [f"{a}*{b}" for i, a in enumerate(lin) for b in lin[i + 1:]]
    pool += [f"{x}*abs({x})" for x in lin]
    if axis == "lateral":
        pool += ["alpha"] + [f"alpha*{x}" for x in lin]
    else:
        pool += ["beta**2", "abs(beta)"]
    pool += [f"{x}**3" for x in lin]
    pool += ["mach"] + [f"{x}*mach" for x in lin] + (["alpha*mach"] if axis == "lateral" else [])
    pool += list(extra)
    return list(dict.fromkeys(parse_term(x, axis).name for x in pool))


@dataclass
class Step:
    """One step of the search: what happened (start, enter, leave), to which term, its
    partial F, and the model's R^2, PSE and terms after it."""

    action: str
    term: str
    F: float
    R2: float
    PSE: float
    terms: tuple


@dataclass
class CoefficientStructure:
    """The search and its result for one coefficient: ``steps`` are the method's record of the
    search (stepwise: its :class:`Step` s; orthogonal functions: the ranked functions),
    ``chosen_step`` the index of the one kept; ``details`` what else the method reports."""

    coefficient: str
    steps: list
    chosen_step: int
    terms: tuple
    parameters: dict
    vif: dict
    condition_number: float
    excluded: dict
    fit: dict
    details: dict = field(default_factory=dict)


@dataclass
class StructureResult:
    """Per coefficient of ``axis`` its :class:`CoefficientStructure`; the method, its options
    and the records."""

    axis: str
    coefficients: dict
    options: dict
    records: list
    samples: int
    seconds: float
    pool: list = field(default_factory=list)
    method: str = "stepwise"
    smoothed: dict = field(default_factory=dict)  # {record: the channels smoothed for the terms}

    @property
    def model(self) -> ModelSpec:
        """The chosen structure as a model file's :class:`ModelSpec`."""
        return ModelSpec(self.axis, {c: list(s.terms) for c, s in self.coefficients.items()})


class TermSelection(Estimator):
    """Base of the structure-selection methods: per coefficient of an axis, which terms of a
    pool of candidates its model needs (a method's ``_coefficient`` decides).

    Parameters
    ----------
    axis : "lateral" (Cy, Cl, Cn) or "longitudinal" (CL, CD, Cm).
    terms : expressions added to the pool (e.g. "beta*abs(beta)", "alpha**2").
    pool : "default" (:func:`candidate_pool`) or "given": only ``terms``.
    keep : terms held in every coefficient's model from the start (never removed): "linear"
        (default: the contract's linear terms of each coefficient, so that the search is over
        what the data support beyond them), a list of expressions, or none (an empty list:
        SIDPAC's free search).
    colored_residual_correction : the kept model's stds corrected for coloured residuals.
    smoothing : the measured motion channels (alpha, beta, p, q, r) the candidate terms are
        built from, smoothed for the search (zero-phase Savitzky-Golay, 0.4 s; the kept model
        is refitted on the measured ones): "none" (default) none, "angles" the flow angles
        alpha and beta where their white noise is measurable (:func:`smoothed_motion`), "auto"
        every motion channel where its white noise is measurable, "savgol" all of them (the
        coefficients are always the measured ones); "fourier" the flow angles and
        "fourier-motion" every motion channel, where noisy, by the global Fourier smoother
        (:mod:`.fourier_smoother`, SIDPAC's ``smoo``: a Wiener filter whose cutoff follows
        each channel's spectrum) instead of the Savitzky-Golay; "fourier-exchange" as "fourier",
        then each kept non-linear term replaced by the pool candidate of the same variables
        whose measured-channel fit has the lowest residual sum of squares, if lower than its own
        (:func:`exchange_terms`), and terms dropped while that lowers the measured-channel PSE
        (:func:`eliminate_terms`). "none" is the default because
        every smoothing, which keeps a long record's noisy alpha from entering as proxy terms,
        chooses less often the right one of two nearly collinear powers (alpha^2 against
        alpha^3: the noise left in the smoothed alpha's band is no longer white), and
        "fourier-exchange", whose measured channels choose the power, can still keep a smoothed
        search's extra terms on a tumbling flight (what the smoothing cut from a fast sideslip); the
        reconstructed record (``flightid reconstruct``) takes that noise out at its source.
    """

    def __init__(self, axis="lateral", terms=(), pool="default", keep="linear", colored_residual_correction=True,
                 smoothing="none"):
        self.axis, self.terms, self.pool, self.keep = axis, terms, pool, keep
        self.colored_residual_correction, self.smoothing = colored_residual_correction, smoothing

    def _checked_options(self) -> None:
        """The options every selection method takes; a method's own extend it."""
        check_choice("axis", self.axis, tuple(VARIABLES))
        check_choice("pool", self.pool, ("default", "given"))
        check_choice("smoothing", self.smoothing, SMOOTHING)
        if isinstance(self.terms, str):
            raise FlightIDError("terms must be a list of expressions")
        if self.pool == "given" and not self.terms:
            raise FlightIDError(f"{self.method}: pool \"given\" needs at least one expression in terms (--terms)")

    def _checked(self) -> tuple[list[str], dict]:
        """The options checked; the pool (held-in terms first) and {coefficient: held-in terms}."""
        self._checked_options()
        keep = [] if self.keep in ("none", None) else [self.keep] if isinstance(self.keep, str) and \
            self.keep != "linear" else self.keep
        pool = candidate_pool(self.axis, self.terms) if self.pool == "default" else \
            list(dict.fromkeys(parse_term(x, self.axis).name for x in self.terms))
        kept = {c: list(ts) for c, ts in contract_terms(self.axis).items()} if keep == "linear" else \
            {c: [parse_term(x, self.axis).name for x in keep] for c in AXIS_COEFFICIENTS[self.axis]}
        return list(dict.fromkeys([t for ts in kept.values() for t in ts] + pool)), kept

    def fit(self, records) -> StructureResult:
        """The search on ``records`` (one record or several: their samples stacked)."""
        started = time.perf_counter()
        pool, kept = self._checked()
        recs = record_list(records, "ls")
        _, Y = stacked_tables(recs, (), self.axis)
        absent = absent_terms(recs, self.axis, pool, self.terms if self.pool == "default" else pool)
        pool = [t for t in pool if t not in absent] + (stabiliser_candidates(recs, self.axis, pool)
                                                        if self.pool == "default" else [])
        smoothed = [smoothed_motion(r, self.smoothing) for r in recs]
        X = term_columns([r for r, _ in smoothed], self.axis, pool)
        ends = np.cumsum([len(r) for r in recs])[:-1] if self.colored_residual_correction else None
        unexcited = unexcited_mach_terms(recs, self.axis, pool)
        exchange = self.smoothing in EXCHANGE
        measured = term_columns(recs, self.axis, pool) if exchange or any(chans for _, chans in smoothed) else None
        out = {}
        for coef in AXIS_COEFFICIENTS[self.axis]:
            y = Y[coef].to_numpy(dtype=float)
            out[coef] = cs = self._coefficient(coef, X, y, kept[coef], ends, unexcited)
            cs.excluded.update(absent)
            if exchange:
                cs.terms, cs.details["exchanged"] = exchange_terms(measured, y, cs.terms, kept[coef], cs.excluded,
                                                                   self.axis)
                cs.terms, cs.details["eliminated"] = eliminate_terms(measured, y, cs.terms, kept[coef])
            if measured is not None:  # the smoothing chooses the terms; the refit is on the measured columns
                A = measured[list(cs.terms)].to_numpy(dtype=float)
                cs.parameters, cs.vif, cs.condition_number, cs.fit = refit(coef, A, y, cs.terms, ends)
        return StructureResult(self.axis, out, _plain(self.get_params()), [r.name for r in recs], int(len(X)),
                               time.perf_counter() - started, pool, self.method,
                               {rec.name: chans for rec, (_, chans) in zip(recs, smoothed) if chans})

    def _coefficient(self, coef, X, y, keep, ends, unexcited) -> CoefficientStructure:
        """The selection for one coefficient: ``X`` the pool's columns, ``keep`` its held-in terms,
        ``unexcited`` {term: why} of the terms the records do not excite."""
        raise NotImplementedError

    @staticmethod
    def _candidates(X, keep, unexcited) -> tuple[np.ndarray, list, list, list, dict]:
        """The pool's columns as an array, their names, the usable ones (:func:`screen_candidates`),
        the held-in terms' indices among the usable ones, and {left out: why}."""
        names = list(X.columns)
        A = X.to_numpy(dtype=float)
        usable, excluded = screen_candidates(A, names, unexcited)
        cols = [j for j in range(len(names)) if usable[j]]
        return A, names, cols, [cols.index(names.index(k)) for k in keep if usable[names.index(k)]], excluded


class StepwiseRegression(TermSelection):
    """Stepwise regression of one axis's measured coefficients (see the module docstring).

    Parameters
    ----------
    f_in, f_out : partial-F thresholds to enter and to leave (4 and 4; ``f_out`` <= ``f_in``).
    max_steps : cap on the steps per coefficient.
    pse_variance : the PSE's sigma_max^2: "total" (the variance of the coefficient about its
        mean), "linear" (the residual variance of the start model) or "pool" (of the fit on
        every usable candidate); see the module docstring.
    criterion : "pse" (the model of minimum PSE kept) or "f_test" (the search with thresholds
        from the F distribution at ``level`` on the coloured residuals' effective sample size;
        its last model kept).
    level : the F test's level for ``criterion="f_test"`` (0.99).
    """

    method = "stepwise"

    def __init__(self, axis="lateral", f_in=F_IN, f_out=F_OUT, terms=(), pool="default", keep="linear", max_steps=100,
                 colored_residual_correction=True, pse_variance="total", criterion="pse", level=0.99, smoothing="none"):
        super().__init__(axis, terms, pool, keep, colored_residual_correction, smoothing)
        self.f_in, self.f_out, self.max_steps = f_in, f_out, max_steps
        self.pse_variance, self.criterion, self.level = pse_variance, criterion, level

    def _checked_options(self) -> None:
        super()._checked_options()
        check_number("f_in", self.f_in, 0.0, low_open=True)
        check_number("f_out", self.f_out, 0.0, self.f_in)
        check_choice("pse_variance", self.pse_variance, ("total", "linear", "pool"))
        check_choice("criterion", self.criterion, ("pse", "f_test"))
        check_number("level", self.level, 0.0, 1.0, low_open=True, high_open=True)

    def _coefficient(self, coef, X, y, keep, ends, unexcited) -> CoefficientStructure:
        A, names, cols, kept, excluded = self._candidates(X, keep, unexcited)
        Au, used = A[:, cols], [names[j] for j in cols]
        f_in, f_out, s2 = self.f_in, self.f_out, None
        if self.criterion == "f_test" or self.pse_variance == "pool":
            pool_res = _residual(Au, y)
            s2 = float(pool_res @ pool_res) / max(len(y) - Au.shape[1] - 1, 1)
            if self.criterion == "f_test":
                f_in = f_out = f_threshold(pool_res, Au.shape[1] + 1, self.level)
        if self.pse_variance == "linear":
            start = _residual(Au[:, kept], y)
            s2 = float(start @ start) / max(len(y) - len(kept) - 1, 1)
        steps = search(Au, y, used, f_in, f_out, kept, int(self.max_steps),
                       s2 if self.pse_variance != "total" else None)
        best = len(steps) - 1 if self.criterion == "f_test" else int(np.argmin([s.PSE for s in steps]))
        terms = steps[best].terms
        params, vif, cond, fit = refit(coef, A[:, [names.index(t) for t in terms]], y, terms, ends)
        return CoefficientStructure(coef, steps, best, terms, params, vif, cond, excluded, fit)


def smoothed_motion(record, smoothing: str):
    """The record with its measured motion channels (:data:`MOTION_CHANNELS`) smoothed for the
    candidate terms, and the channels smoothed. Equation error on noisy regressors is biased
    (the noise in alpha attenuates Cm_alpha), and the bias is a systematic residual shaped like
    the true signal: any candidate that carries the true alpha better than the noisy alpha does
    (the airspeed of a phugoid, a sideslip moving with the pitch) explains part of it, more so
    the more samples there are, so a noisy record would have terms kept that are not there.
    ``smoothing`` "angles": the flow angles (:data:`FLOW_ANGLES`) whose white noise is
    measurable (:func:`~flightid.estimators.smoothers.channel_noise`), so a clean record is
    left as it is, and from which the smoothing takes out no more than the noise
    (:data:`SMOOTHING_REMOVES_AT_MOST`); "auto": every motion channel so; "savgol": all;
    "fourier", "fourier-motion": as "angles" and "auto" by the global Fourier smoother;
    "none": none."""
    if smoothing == "none":
        return record, []
    channels, fourier = _SMOOTHED[smoothing]
    smoothed = {}
    for c in channels:
        if not record.has(c):
            continue
        x = record[c]
        sigma, _, noisy = channel_noise(x)
        s = smooth_fourier(record.t, x) if fourier else smooth_savgol(record.t, x)
        if smoothing == "savgol" or (noisy and np.std(x - s) <= SMOOTHING_REMOVES_AT_MOST * sigma):
            smoothed[c] = s
    return (record.with_channels(**smoothed) if smoothed else record), list(smoothed)


def exchange_terms(X, y: np.ndarray, terms, keep, excluded, axis: str) -> tuple[tuple, dict]:
    """Miller's replacement step ("Subset Selection in Regression", ch. 3) on the measured
    columns ``X`` (a DataFrame of the pool): each kept term that is not held in (``keep``) and
    not linear (of degree 2 or more) is replaced by the pool candidate of the same variables (alpha**2,
    alpha*abs(alpha), alpha**3; not in ``excluded``, not in the model) whose fit of ``y`` with
    the other terms has the lowest residual sum of squares, if lower than the term's own; passes
    repeat until none is replaced. The search on smoothed channels decides how many terms and
    in which variables, the channels as measured which of two nearly collinear powers: the
    noise left in a smoothed channel's band is coloured and tips that choice. The terms and
    {replaced: replacement}."""
    terms = list(terms)
    origin = {t: t for t in terms}
    parsed = {t: parse_term(t, axis) for t in X.columns}
    variables = {t: set(p.variables) for t, p in parsed.items()}
    degree = {t: sum(e + a for _, e, a in p.factors) for t, p in parsed.items()}
    for _ in range(len(terms) + 1):
        changed = False
        for i, t in enumerate(terms):
            if t in keep or degree[t] < 2:
                continue
            others = [X[u].to_numpy(dtype=float) for u in terms if u != t]
            rss = {c: _rss(np.column_stack(others + [X[c].to_numpy(dtype=float)]), y)
                   for c in X.columns if c == t or (variables[c] == variables[t] and c not in terms
                                                    and c not in excluded)}
            best = min(rss, key=rss.get)
            if best != t and rss[best] < rss[t]:
                origin[best] = origin.pop(t)
                terms[i], changed = best, True
        if not changed:
            break
    return tuple(terms), {was: now for now, was in origin.items() if was != now}


def eliminate_terms(X, y: np.ndarray, terms, keep) -> tuple[tuple, list]:
    """Backward elimination on the measured columns ``X``: while dropping a term not held in
    (``keep``) lowers the PSE of the fit of ``y`` (``SSE/N + sigma_max^2 p/N``, sigma_max^2 the
    variance of y about its mean, as the search's default), the one whose dropping lowers it most
    is dropped. Terms a smoothed search kept for what the smoothing took out of a fast channel
    (a tumbling flight's sideslip) do not lower the measured channels' PSE. The terms and the
    ones dropped, in order."""
    terms, dropped, n, s2 = list(terms), [], len(y), float(np.var(y))

    def pse(ts):
        return _rss(X[list(ts)].to_numpy(dtype=float), y) / n + s2 * (len(ts) + 1) / n

    while any(t not in keep for t in terms):
        now = pse(terms)
        after = {t: pse([u for u in terms if u != t]) for t in terms if t not in keep}
        t = min(after, key=after.get)
        if after[t] >= now:
            break
        terms.remove(t)
        dropped.append(t)
    return tuple(terms), dropped


def _rss(A: np.ndarray, y: np.ndarray) -> float:
    """The residual sum of squares of the fit of y on an intercept and the columns of ``A``."""
    r = _residual(A, y)
    return float(r @ r)


def _residual(A: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The residual of the least-squares fit of y on an intercept and the columns of ``A``."""
    D = np.column_stack([np.ones(len(y)), A])
    return y - D @ np.linalg.lstsq(D, y, rcond=None)[0]


def f_threshold(res: np.ndarray, p: int, level: float) -> float:
    """The partial-F threshold at ``level`` for coloured residuals ``res`` of a p-parameter fit:
    ``F_level(1, N_eff - p) N / N_eff``, N_eff = N (1 - rho) / (1 + rho) from the lag-1
    autocorrelation rho of ``res`` (clipped to [0, 1): white or coloured, never more than N)."""
    n = len(res)
    r = res - res.mean()
    rho = min(max(float(r[1:] @ r[:-1]) / max(float(r @ r), 1e-300), 0.0), 0.999)
    n_eff = max(n * (1.0 - rho) / (1.0 + rho), p + 2.0)
    from scipy import stats  # deferred: scipy.stats is slow to import, and only the F-test rule needs it

    return float(stats.f.ppf(level, 1, n_eff - p) * n / n_eff)


def absent_terms(records, axis: str, pool, given) -> dict:
    """{term: why} of the default pool's terms in a variable the records lack (the longitudinal
    pool's sideslip terms on a record without beta); a term the user gave (``given``) is not
    dropped: its missing channel is an error."""
    user = {parse_term(x, axis).name for x in given}
    out = {}
    for rec in records:
        for t in pool:
            if t not in user and t not in out and "beta" in parse_term(t, axis).variables and axis == "longitudinal" \
                    and not rec.has("beta"):
                out[t] = f"channel 'beta' missing in {rec.name}"
    return out


def stabiliser_candidates(records, axis: str, pool) -> list[str]:
    """["ih"] where the longitudinal default pool should carry the stabiliser: every record has
    the channel ih, and the stacked ih passes the rule every candidate passes
    (:func:`screen_candidates`: it varies and is not the same as the constant), so a trim moved
    during the records is a term the search can take; else none."""
    if axis != "longitudinal" or "ih" in pool or not records or not all(r.has("ih") for r in records):
        return []
    usable, _ = screen_candidates(term_columns(records, axis, ["ih"]).to_numpy(dtype=float), ["ih"])
    return ["ih"] if usable[0] else []


def constant_correlation(x: np.ndarray) -> float:
    """|correlation| (about zero, the cosine) of the column ``x`` with the constant column of ones."""
    return float(abs(x.sum()) / (np.sqrt(len(x)) * (np.sqrt(x @ x) + 1e-300)))


def unexcited_mach_terms(records, axis: str, pool) -> dict:
    """{term: why} of the pool's Mach terms where the records do not excite the Mach number (it
    is the same as the constant, :data:`SAME_CORRELATION`): a product ``x*mach`` then differs from
    ``x`` only by the Mach number's small variation, so it is not excited either, whatever its
    own correlations."""
    terms = [t for t in pool if "mach" in parse_term(t, axis).variables]
    if not terms:
        return {}
    m = term_columns(records, axis, ["mach"])["mach"].to_numpy(dtype=float)
    cos = constant_correlation(m)
    if cos <= SAME_CORRELATION:
        return {}
    why = (f"not excited: the Mach number varies by {100 * m.std() / abs(m.mean()):.2g} % of its mean "
           f"(the same as the constant, |correlation| {cos:.5f})")
    return {t: why for t in terms}


def screen_candidates(A: np.ndarray, names: list[str], unexcited=None) -> tuple[np.ndarray, dict]:
    """Which candidates the search may use: not those ``unexcited`` ({name: why}) says, nor those
    that do not vary, nor those the same as the constant or as a simpler (earlier) candidate up
    to a factor; {name: why} of the ones left out."""
    Ac = A - A.mean(axis=0)
    norm = np.sqrt(np.einsum("ij,ij->j", Ac, Ac))
    scale = np.sqrt(np.einsum("ij,ij->j", A, A)) + 1e-300
    usable = norm > MIN_RELATIVE_STD * scale
    excluded = {names[j]: "does not vary in the records" for j in np.where(~usable)[0]}
    for j, name in enumerate(names):
        if usable[j] and name in (unexcited or {}):
            usable[j] = False
            excluded[name] = unexcited[name]
    # |cosine| of a candidate with the constant column: above SAME_CORRELATION the candidate is
    # the intercept up to a variation too small to tell apart (a Mach number that barely moves)
    cosine = np.abs(A.sum(axis=0)) / (np.sqrt(len(A)) * scale)
    for j in np.where(usable & (cosine > SAME_CORRELATION))[0]:
        usable[j] = False
        excluded[names[j]] = (f"not excited: the same as the constant (|correlation| {cosine[j]:.5f}, "
                              f"std {100 * norm[j] * np.sqrt(len(A)) / max(abs(A[:, j].sum()), 1e-300):.2g} % of its mean)")
    Z = Ac[:, usable] / norm[usable]
    idx = np.where(usable)[0]
    R = np.einsum("ij,ik->jk", Z, Z)  # not BLAS's threads: they stall on a loaded machine
    for a in range(len(idx)):
        if not usable[idx[a]]:
            continue
        for b in np.where(np.abs(R[a, a + 1:]) > SAME_CORRELATION)[0] + a + 1:
            if usable[idx[b]]:
                usable[idx[b]] = False
                excluded[names[idx[b]]] = f"the same as {names[idx[a]]} (|correlation| {abs(R[a, b]):.5f})"
    return usable, excluded


def search(A: np.ndarray, y: np.ndarray, names: list[str], f_in: float, f_out: float, keep=(),
           max_steps: int = 100, sigma2: float | None = None) -> list[Step]:
    """Forward selection and backward elimination by partial F on the candidate columns ``A``
    (an intercept always in the model; ``keep`` column indices held in): the steps, the first
    being the start model. All on the correlation matrix of the centred candidates and their
    correlations with y, computed once: a step costs nothing that grows with the samples.
    ``sigma2``: the PSE's sigma_max^2 (None: the variance of y about its mean)."""
    n = len(y)
    Z = A - A.mean(axis=0)
    Z = Z / np.sqrt(np.einsum("ij,ij->j", Z, Z))
    yc = y - y.mean()
    gram = _Gram(np.einsum("ij,ik->jk", Z, Z), np.einsum("ij,i->j", Z, yc), float(yc @ yc), n)
    gram.sigma2 = float(yc @ yc) / n if sigma2 is None else float(sigma2)
    inside = list(keep)
    steps = [gram.step("start", ", ".join(names[j] for j in keep), np.nan, inside, names)]
    seen = {frozenset(inside)}
    for _ in range(max_steps):
        j, F = gram.best_entry(inside)
        if j is None or F < f_in or frozenset(inside + [j]) in seen:
            break  # nothing enters, or the search would cycle back to a model it has had
        inside.append(j)
        seen.add(frozenset(inside))
        steps.append(gram.step("enter", names[j], F, inside, names))
        k, F = gram.worst_member(inside, keep)
        if k is not None and F < f_out:
            inside.remove(k)
            seen.add(frozenset(inside))
            steps.append(gram.step("leave", names[k], F, inside, names))
    return steps


class _Gram:
    """The least-squares fits of subsets of standardised candidates from their correlation
    matrix ``G``, their correlations ``c`` with the centred y and its sum of squares ``sst``."""

    def __init__(self, G, c, sst, n):
        self.G, self.c, self.sst, self.n = G, c, sst, n
        self.sigma2 = sst / n

    def fit(self, inside) -> tuple[np.ndarray, np.ndarray, float]:
        """(coefficients, inverse of the subset's G, SSE) of the model ``inside``."""
        if not inside:
            return np.zeros(0), np.zeros((0, 0)), self.sst
        P = np.linalg.pinv(self.G[np.ix_(inside, inside)])
        b = P @ self.c[inside]
        return b, P, max(self.sst - float(self.c[inside] @ b), 1e-300 * self.sst)

    def step(self, action, term, F, inside, names) -> Step:
        sse = self.fit(inside)[2]
        p, n = len(inside) + 1, self.n
        return Step(action, term, float(F), 1.0 - sse / self.sst if self.sst > 0 else float("nan"),
                    sse / n + self.sigma2 * p / n, tuple(names[j] for j in inside))

    def best_entry(self, inside) -> tuple[int | None, float]:
        """The candidate of largest partial F to enter, and its F: each candidate's SSE
        reduction (c_j - G_jS b)^2 / (G_jj - G_jS G_SS^-1 G_Sj), all candidates at once."""
        b, P, sse = self.fit(inside)
        GjS = self.G[:, inside]
        num = self.c - GjS @ b
        den = np.diag(self.G) - np.einsum("js,st,jt->j", GjS, P, GjS)
        gain = np.where(den > 1e-10, num * num / np.where(den > 1e-10, den, 1.0), -np.inf)
        gain[inside] = -np.inf
        j = int(np.argmax(gain))
        dof = self.n - len(inside) - 2
        if not np.isfinite(gain[j]) or gain[j] <= 0 or dof <= 0:
            return None, 0.0
        return j, float(gain[j] / max(sse - gain[j], 1e-300 * self.sst) * dof)

    def worst_member(self, inside, keep) -> tuple[int | None, float]:
        """The model term (not held in) of smallest partial F to leave, and its F: the SSE
        increase of dropping term i is b_i^2 / [G_SS^-1]_ii."""
        free = [j for j in inside if j not in keep]
        if not free:
            return None, np.inf
        b, P, sse = self.fit(inside)
        s2 = sse / max(self.n - len(inside) - 1, 1)
        F = b * b / np.maximum(np.diag(P), 1e-300) / s2
        pos = [inside.index(j) for j in free]
        k = pos[int(np.argmin(F[pos]))]
        return inside[k], float(F[k])


def refit(coef: str, A: np.ndarray, y: np.ndarray, terms, ends) -> tuple[dict, dict, float, dict]:
    """Least squares of the kept model (intercept first): parameters with stds (the wider of
    the plain and the coloured-residual corrected standard error, ``ends`` None: plain), the
    variance inflation factors, the condition number of the regressors' correlation matrix and
    the fit (R^2, residual std, and ``covariance``: the parameters' covariance in their order,
    the correlations of the plain or the coloured-residual one, scaled to those stds)."""
    n = len(y)
    D = np.column_stack([np.ones(n), A])
    theta, res, s2, P = ordinary_least_squares(D, y)
    cov = s2 * P if ends is None else colored_covariance(D, res, P, ends)
    plain = np.sqrt(np.clip(np.diag(s2 * P), 0, None))
    se = plain if ends is None else np.fmax(plain, np.sqrt(np.clip(np.diag(cov), 0, None)))
    scale = se / np.sqrt(np.clip(np.diag(cov), 1e-300, None))
    names = ("0",) + tuple(terms)
    params = {f"{coef}_{x}": {"value": float(t), "std": float(s), "plain_std": float(p)}
              for x, t, s, p in zip(names, theta, se, plain)}
    vif, cond = collinearity(A, terms)
    yc = y - y.mean()
    fit = {"R2": 1.0 - float(res @ res) / float(yc @ yc) if yc @ yc > 0 else float("nan"),
           "residual_std": float(np.sqrt(res @ res / n)), "n": n,
           "covariance": (cov * np.outer(scale, scale)).tolist()}
    return params, vif, cond, fit


def derivative_along(result: StructureResult, records, coefficient: str, variable: str) -> tuple:
    """The chosen model's derivative of ``coefficient`` by the term variable ``variable`` at
    every sample of ``records`` (stacked): the sum over its terms of each parameter times the
    term's slope (:func:`~flightid.models.terms.term_slopes`), and the rows G (samples, 1 + terms;
    the intercept's column 0) whose G C G' with the refit's covariance C is the variance of any
    mean of those derivatives (g the mean of G's rows: g C g'). Returns (derivative, G, C)."""
    cs = result.coefficients[coefficient]
    G = term_slopes(records, result.axis, cs.terms, variable).to_numpy(dtype=float) if cs.terms else \
        np.zeros((sum(len(r) for r in record_list(records, "ls")), 0))
    G = np.column_stack([np.zeros(len(G)), G])
    theta = np.array([p["value"] for p in cs.parameters.values()])
    return G @ theta, G, np.asarray(cs.fit["covariance"], dtype=float)


def collinearity(A: np.ndarray, terms) -> tuple[dict, float]:
    """Variance inflation factors {term: VIF} (the diagonal of the inverse correlation matrix)
    and the condition number of the correlation matrix of the regressors ``A``."""
    if A.shape[1] == 0:
        return {}, 1.0
    Z = A - A.mean(axis=0)
    Z = Z / np.sqrt(np.einsum("ij,ij->j", Z, Z))
    R = np.einsum("ij,ik->jk", Z, Z)
    w = np.linalg.eigvalsh(R)
    vif = np.diag(np.linalg.pinv(R))
    return dict(zip(terms, vif.tolist())), float(w[-1] / max(w[0], 1e-300))
