"""Frequency-domain equation error (``fdee``), batch and recursive (Morelli's method).

The regressors and the measured coefficients of :mod:`flightid.coefficients` (the models ls
fits, both axes) are taken to the frequency domain by the finite Fourier transform

    X(f) = dt * sum_k (x_k - mean x) exp(-i 2 pi f (t_k - t_0))

evaluated directly on an arbitrary frequency grid (not the FFT bins; default
:data:`FREQUENCY_BAND` in steps of :data:`FREQUENCY_STEP`). The zero frequency is never on the
grid and the means are removed before the transform, so the bias terms (Cy_0, ...) drop out of
the model exactly: they are not estimated (``diagnostics["not_estimated"]``). Each coefficient
is fitted by complex least squares ``Y(f) = X(f) theta`` (theta real: the real and imaginary
parts stacked). The standard errors are the wider of the plain ones, s^2 (A'A)^-1, and the
ones corrected for the residual spectrum (Morelli & Klein): frequencies closer than 1/T (T
the record length) have correlated residuals, and the covariance becomes
M^-1 [sum_j sum_k A_j' R(j-k) A_k] M^-1 with R estimated from the residuals at each frequency
lag (``diagnostics["std_source"]`` says which is reported). Neither sees a model that is wrong
in a way that changes over the record (model-structure error): the delete-a-block jackknife
does (``jackknife_blocks``, :func:`~flightid.statistics.with_structure_error`'s rule). The
transform is linear in the samples, so the record with block b deleted (its samples set to the
record's mean) has the transform X - X_b, X_b the transform of block b alone at the same
frequencies: each deletion's refit is a closed-form complex least squares, all blocks at once
(:func:`deleted_block_covariance`).

The transforms are sums over samples, so they can be updated one sample at a time
(:class:`FourierAccumulator`, O(n_freq) per sample per channel): ``recursive=True`` gives
the estimate and its std every ``every`` seconds of data (``diagnostics["recursive"]``), the
last one from the whole record, equal to the batch estimate. The recursive estimates use the
design columns of the whole record's identifiability diagnosis (inseparable inputs merged the
same way throughout), and the coefficients are computed from the whole record first (the
angular accelerations, where the record lacks them, come from a smoothing differentiator).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..coefficients import stacked_tables
from ..errors import FlightIDError
from ..records import Estimate, FlightRecord
from ..statistics import JACKKNIFE_BLOCKS, block_starts, residual_statistics, with_structure_error
from ..models import axes as ax
from . import identifiability as ident
from ..base import axis_diagnostics, check_integer, check_number
from .axis_fit import AxisEstimator, AxisFit
from .coefficient_fit import model_coefficients
from .least_squares import _design_columns, coefficient_entries

#: Default frequency band (Hz) and step (Hz): rigid-body dynamics of a transport aircraft.
FREQUENCY_BAND = (0.1, 2.0)
FREQUENCY_STEP = 0.04
#: Why the bias terms are absent from an fdee estimate.
NOT_ESTIMATED = "bias term: drops out in the frequency domain (zero frequency excluded, means removed)"


def frequency_grid(frequencies=None, band=FREQUENCY_BAND, step=FREQUENCY_STEP) -> np.ndarray:
    """The frequencies (Hz, sorted, each once): ``frequencies`` as given, else ``band`` (low,
    high) in steps of ``step``. Bad values are one-line FlightIDErrors."""
    if frequencies is not None:
        if isinstance(frequencies, (str, bytes)) or not hasattr(frequencies, "__len__"):
            raise FlightIDError(f"frequencies must be a list of frequencies in Hz; got {frequencies!r}")
        for f in frequencies:
            check_number("each frequency (Hz)", f, -np.inf)
            if f <= 0:
                raise FlightIDError(f"frequencies must be above 0 Hz (the zero frequency carries the bias terms, "
                                    f"which drop out); got {f:g}")
        grid = np.unique(np.asarray(frequencies, dtype=float))
    else:
        if isinstance(band, (str, bytes)) or not hasattr(band, "__len__") or len(band) != 2:
            raise FlightIDError(f"band must be [low, high] in Hz; got {band!r}")
        check_number("band low (Hz)", band[0], 0.0, low_open=True)
        check_number("band high (Hz)", band[1], band[0], low_open=True)
        check_number("step (Hz)", step, 0.0, low_open=True)
        count = int(math.floor((band[1] - band[0]) / step + 1e-9)) + 1
        grid = band[0] + step * np.arange(count)
    if len(grid) < 2:
        raise FlightIDError(f"too few frequencies ({len(grid)}): give at least 2")
    return grid


def check_record_grid(record: FlightRecord, grid: np.ndarray) -> None:
    """One-line FlightIDError where ``record`` cannot carry ``grid``: a frequency at or above
    its Nyquist frequency, or a record shorter than one period of the lowest frequency."""
    nyquist = 0.5 / record.dt
    if grid[-1] >= nyquist:
        raise FlightIDError(f"{record.name}: frequency {grid[-1]:g} Hz is above the Nyquist frequency "
                            f"{nyquist:g} Hz of its {1 / record.dt:g} Hz samples")
    length = len(record) * record.dt
    if length * grid[0] < 1.0:
        raise FlightIDError(f"{record.name}: record too short ({length:g} s) for the lowest frequency "
                            f"{grid[0]:g} Hz (needs at least {1 / grid[0]:g} s)")


def fourier_transform(t: np.ndarray, x: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """The finite Fourier transforms (n_freq, n_columns) of the columns of ``x`` (n, m),
    means removed, at ``grid`` (Hz): dt * sum_k (x_k - mean) exp(-i 2 pi f (t_k - t_0))."""
    dt = float((t[-1] - t[0]) / (len(t) - 1))
    kernel = np.exp(np.outer(-2j * np.pi * grid, t - t[0]))
    return dt * (kernel @ (x - x.mean(axis=0)))


def block_transforms(t: np.ndarray, x: np.ndarray, grid: np.ndarray, starts) -> np.ndarray:
    """The transforms (B, n_freq, n_columns) of each block of the record alone (block b the rows
    ``starts[b]`` to ``starts[b + 1]``), the whole record's means removed, at the same
    frequencies and time origin as :func:`fourier_transform`: they sum to it, and the record
    with block b deleted (its samples set to the means) has the transform X - X_b."""
    dt = float((t[-1] - t[0]) / (len(t) - 1))
    kernel = np.exp(np.outer(-2j * np.pi * grid, t - t[0]))
    xc = x - x.mean(axis=0)
    ends = list(starts[1:]) + [len(t)]
    return np.stack([dt * (kernel[:, a:b] @ xc[a:b]) for a, b in zip(starts, ends)])


def deleted_block_covariance(A: np.ndarray, b: np.ndarray, Ab: np.ndarray, bb: np.ndarray) -> np.ndarray:
    """Delete-a-block jackknife covariance of the real theta of ``b = A theta`` (A (n, 2, k)
    and b (n, 2) the real and imaginary parts of the stacked transforms), ``Ab`` (B, n, 2, k)
    and ``bb`` (B, n, 2) each block's own transforms (zero on the other records' rows): each
    deletion refitted exactly on A - A_b, b - b_b, all at once; (B - 1)/B sum_b (d_b - mean d)^2.
    Directions a deletion leaves undetermined are left out of its refit (pseudo-inverse)."""
    Ad, bd = A[None] - Ab, b[None] - bb
    M = np.einsum("bjak,bjal->bkl", Ad, Ad)
    r = np.einsum("bjak,bja->bk", Ad, bd)
    theta = np.einsum("bkl,bl->bk", np.linalg.pinv(M, rcond=1e-10, hermitian=True), r)
    D = theta - theta.mean(axis=0)
    B = len(D)
    return (B - 1) / B * (D.T @ D)


class FourierAccumulator:
    """Finite Fourier transforms of m channels at fixed frequencies, one sample at a time:
    each :meth:`update` adds ``x_k exp(-i w t_k)`` (O(n_freq m)); :meth:`transforms` removes
    the running mean, so that after the last sample they equal :func:`fourier_transform`."""

    def __init__(self, grid: np.ndarray, channels: int, dt: float, t0: float = 0.0):
        self.omega = -2j * np.pi * np.asarray(grid, dtype=float)
        self.dt, self.t0 = float(dt), float(t0)
        self.sums = np.zeros((len(grid), channels), complex)
        self.ones = np.zeros(len(grid), complex)   # the transform of a constant 1
        self.total = np.zeros(channels)
        self.count = 0

    def update(self, t: float, x: np.ndarray) -> None:
        phasor = np.exp(self.omega * (t - self.t0))
        self.sums += phasor[:, None] * x
        self.ones += phasor
        self.total += x
        self.count += 1

    def transforms(self) -> np.ndarray:
        mean = self.total / max(self.count, 1)
        return self.dt * (self.sums - self.ones[:, None] * mean)

    @property
    def length(self) -> float:
        return self.count * self.dt


def correlated_lags(length: float, grid: np.ndarray) -> int:
    """How many grid steps apart residuals stay correlated: those within 1/T (T the record
    length, the width of the finite record's spectral window), by the grid's median step."""
    step = float(np.median(np.diff(grid))) if len(grid) > 1 else np.inf
    return int(min(math.floor(1.0 / (length * step)), len(grid) - 1)) if length > 0 else 0


def colored_covariance(blocks: list[tuple[np.ndarray, np.ndarray, int]], M_inv: np.ndarray) -> np.ndarray:
    """Parameter covariance corrected for residuals correlated across frequency (Morelli &
    Klein): M^-1 [sum_j sum_k A_j' R(j-k) A_k] M^-1 over each record's ``(A, E, lags)``: A
    (n_freq, r, k) the rows of each frequency, E (n_freq, r) its residuals, R(m) their sample
    cross-covariance at lag m <= ``lags``; the records' middle terms add."""
    k = M_inv.shape[0]
    G = np.zeros((k, k))
    for A, E, lags in blocks:
        n = len(E)
        G += np.einsum("jak,ab,jbl->kl", A, E.T @ E / n, A)
        for m in range(1, lags + 1):
            R = E[:-m].T @ E[m:] / n
            term = np.einsum("jak,ab,jbl->kl", A[:-m], R, A[m:])
            G += term + term.T
    return M_inv @ G @ M_inv


def complex_least_squares(parts: list[tuple[np.ndarray, np.ndarray, int]], deleted=None) -> dict:
    """Real theta of ``Y(f) = X(f) theta`` over every record's ``(X (n_freq, k), Y (n_freq,),
    lags)``, real and imaginary parts stacked: theta, the plain and the residual-spectrum
    corrected std, the frequency-domain R^2; with ``deleted`` (each record's ``(X_b (B, n_freq, k),
    Y_b (B, n_freq))``, :func:`block_transforms`) also the delete-a-block jackknife's std."""
    A = np.concatenate([np.stack([X.real, X.imag], axis=1) for X, _, _ in parts])   # (n_f, 2, k)
    b = np.concatenate([np.stack([Y.real, Y.imag], axis=1) for _, Y, _ in parts])   # (n_f, 2)
    n_rows, k = 2 * len(b), A.shape[2]
    M = np.einsum("jak,jal->kl", A, A)
    M_inv = np.linalg.pinv(M)
    theta = M_inv @ np.einsum("jak,ja->k", A, b)
    E = b - A @ theta
    plain = float(np.sum(E * E)) / max(n_rows - k, 1) * M_inv
    blocks, start = [], 0
    for X, _, lags in parts:
        stop = start + len(X)
        blocks.append((A[start:stop], E[start:stop], lags))
        start = stop
    colored = colored_covariance(blocks, M_inv)
    total = float(np.sum(b * b))
    out = {"theta": theta, "std_plain": np.sqrt(np.clip(np.diag(plain), 0, None)),
           "std_colored": np.sqrt(np.clip(np.diag(colored), 0, None)),
           "R2": 1.0 - float(np.sum(E * E)) / total if total > 0 else float("nan")}
    if deleted:
        Ab, bb = _stacked_blocks(deleted, [len(X) for X, _, _ in parts])
        out["std_jackknife"] = np.sqrt(np.clip(np.diag(deleted_block_covariance(A, b, Ab, bb)), 0, None))
    return out


def _stacked_blocks(blocks, lengths) -> tuple[np.ndarray, np.ndarray]:
    """Every record's block transforms on the stacked rows, real and imaginary parts stacked:
    (B, n, 2, k) and (B, n, 2), each block zero outside its own record's rows."""
    n, k, B = sum(lengths), blocks[0][0].shape[2], sum(len(Xb) for Xb, _ in blocks)
    Ab, bb = np.zeros((B, n, 2, k)), np.zeros((B, n, 2))
    i, row = 0, 0
    for (Xb, Yb), m in zip(blocks, lengths):
        j = i + len(Xb)
        Ab[i:j, row:row + m] = np.stack([Xb.real, Xb.imag], axis=2)
        bb[i:j, row:row + m] = np.stack([Yb.real, Yb.imag], axis=2)
        i, row = j, row + m
    return Ab, bb


class FrequencyDomain(AxisEstimator):
    """Shared by the frequency-domain estimators: the frequency grid's options, and ``fit``
    through the axis selection (each axis by ``_fit_axis``)."""

    def __init__(self, frequencies: list[float] | None = None, band=FREQUENCY_BAND, step=FREQUENCY_STEP):
        self.frequencies = frequencies
        self.band = band
        self.step = step

    def _checked_options(self) -> None:
        self._grid()

    def _grid(self) -> np.ndarray:
        return frequency_grid(self.frequencies, self.band, self.step)

    def _checked_records(self, records, grid) -> None:
        for rec in records:
            check_record_grid(rec, grid)


class FrequencyEquationError(FrequencyDomain):
    """Frequency-domain equation error (see the module docstring).

    Parameters
    ----------
    frequencies : None (the ``band`` in ``step``) or a list of frequencies in Hz (any grid).
    band, step : the default grid, Hz.
    axis : "auto" (each record on the axes whose control inputs it moves, stated in
        ``diagnostics["axis_selection"]``), "lateral", "longitudinal" or "both":
        :mod:`flightid.models.axes`.
    recursive : also the estimate every ``every`` seconds of data, from transforms updated
        sample by sample (``diagnostics["recursive"]``).
    every : seconds of data between recursive estimates.
    jackknife_blocks : contiguous blocks per record of the delete-a-block jackknife that
        measures model-structure error (exact refits on the transforms with each block's taken
        out); 0 leaves it out. The recursive estimates before the last keep the bound.

    Std of an estimate: the wider of the plain complex least-squares standard error and the
    one corrected for the residual spectrum, replaced by the block jackknife's where that is
    significantly wider (:func:`~flightid.statistics.with_structure_error`).
    """

    method = "fdee"

    def __init__(self, frequencies: list[float] | None = None, band=FREQUENCY_BAND, step=FREQUENCY_STEP, axis="auto", recursive=False,
                 every=1.0, jackknife_blocks=JACKKNIFE_BLOCKS):
        super().__init__(frequencies, band, step)
        self.axis = axis
        self.recursive = recursive
        self.every = every
        self.jackknife_blocks = jackknife_blocks

    def _checked_options(self) -> None:
        super()._checked_options()
        ax.check_axis(self.axis)
        if not isinstance(self.recursive, bool):
            raise FlightIDError(f"recursive must be true or false; got {self.recursive!r}")
        check_number("every (s)", self.every, 0.0, low_open=True)
        check_integer("jackknife_blocks", self.jackknife_blocks, 0)

    def _fit_axis(self, recs: list[FlightRecord], axis: str) -> AxisFit:
        grid = self._grid()
        self._checked_records(recs, grid)
        models = ax.models(axis)
        tables = [stacked_tables([r], (), axis) for r in recs]
        X_all, _ = stacked_tables(recs, (), axis) if len(recs) > 1 else tables[0]
        diagnoses = ident.diagnose_models(X_all, models)
        design = {c: _design_columns(names, diagnoses[c].unidentifiable(), diagnoses[c]) for c, names in models.items()}
        design = {c: (cols[1:], groups[1:]) for c, (cols, groups) in design.items()}  # no intercept
        _check_count(grid, design)
        transforms = [_record_transforms(rec, X, Y, grid, self.jackknife_blocks) for rec, (X, Y) in zip(recs, tables)]
        solved = solve_design(transforms, design, grid)
        params, combos = {}, {}
        for coef, (cols, groups) in design.items():
            entries, found = coefficient_entries(coef, solved[coef]["theta"], solved[coef]["std"], cols, groups,
                                                 models[coef], diagnoses[coef])
            params.update(entries)
            combos.update(found)
        fit = centred_fit(tables, params)
        diagnostics = {"identifiability": ident.diagnoses_to_dict(diagnoses), "samples": int(len(X_all)),
                       "frequencies_hz": [float(f) for f in grid],
                       "frequency_fit": {c: {"R2": s["R2"]} for c, s in solved.items()},
                       "std_source": {c: s["std_source"] for c, s in solved.items()},
                       "standard_errors": standard_errors(solved, design),
                       "not_estimated": {f"{c}_0": NOT_ESTIMATED for c in models}}
        if combos:
            diagnostics["combinations"] = combos
        unident = {f"{c}_{x}": why for c in models for x, why in diagnoses[c].unidentifiable().items()
                   if x in models[c]}
        if unident:
            diagnostics["unidentifiable"] = unident
        if self.recursive:
            diagnostics["recursive"] = recursive_history(recs, tables, design, grid, self.every, solved)
        return AxisFit(params, fit, ident.diagnosis_warnings(diagnoses), diagnostics)


def _check_count(grid: np.ndarray, design: dict) -> None:
    for coef, (cols, _) in design.items():
        if len(grid) < len(cols):
            raise FlightIDError(f"too few frequencies ({len(grid)}) for the {len(cols)} parameters of {coef}: "
                                f"give at least {len(cols)}")


def _record_transforms(rec: FlightRecord, X, Y, grid, blocks: int = 0) -> dict:
    """{column: transform} of a record's regressor and coefficient tables, and the lags; with
    ``blocks``, {column: (B, n_freq) each block's own transform} too (:func:`block_transforms`)."""
    names = list(X.columns) + list(Y.columns)
    data = np.column_stack([X.to_numpy(float), Y.to_numpy(float)])
    Fb = block_transforms(rec.t, data, grid, block_starts([len(rec)], blocks)) if blocks else None
    F = Fb.sum(axis=0) if blocks else fourier_transform(rec.t, data, grid)   # the blocks' sum: one kernel
    out = {"columns": dict(zip(names, F.T)), "lags": correlated_lags(len(rec) * rec.dt, grid)}
    if blocks:
        out["blocks"] = {c: Fb[:, :, j] for j, c in enumerate(names)}
    return out


def solve_design(transforms: list[dict], design: dict, grid) -> dict:
    """{coefficient: complex least squares of its design columns}, over the records'
    transforms (:func:`_record_transforms`): theta, std (the wider), std_source, R2."""
    out = {}
    for coef, (cols, _) in design.items():
        parts = [(np.column_stack([tr["columns"][c] for c in cols]), tr["columns"][coef], tr["lags"])
                 for tr in transforms]
        blocks = [(np.stack([tr["blocks"][c] for c in cols], axis=2), tr["blocks"][coef])
                  for tr in transforms] if all("blocks" in tr for tr in transforms) else None
        s = complex_least_squares(parts, blocks)
        wider = s["std_colored"] > s["std_plain"]
        s["std"] = np.where(wider, s["std_colored"], s["std_plain"])
        s["std_source"] = "residual-spectrum corrected" if wider.any() else "plain"
        if blocks:
            std = with_structure_error(s["std"], s["std_jackknife"], sum(len(Xb) for Xb, _ in blocks))
            s["std_source"] += ", block jackknife" if (std > s["std"]).any() else ""
            s["std"] = std
        out[coef] = s
    return out


def standard_errors(solved: dict, design: dict) -> dict:
    """What the stds are, with each kind's std of each separable parameter beside them:
    {"kind", "plain", "colored", "jackknife" (with the jackknife)}."""
    jackknife = any("std_jackknife" in s for s in solved.values())
    out = {"kind": "the wider of the plain complex least-squares standard error and the residual-spectrum corrected "
                   "one" + ("; the block jackknife where significantly wider (model-structure error)" if jackknife else "")}
    for kind, key in (("plain", "std_plain"), ("colored", "std_colored"), ("jackknife", "std_jackknife")):
        if jackknife or kind != "jackknife":
            out[kind] = {f"{c}_{x}": float(solved[c][key][j]) for c, (cols, groups) in design.items()
                         for j, (x, g) in enumerate(zip(cols, groups)) if g is None}
    return out


def centred_fit(tables: list, parameters: dict) -> dict:
    """{coefficient: residual statistics, n} of the model with ``parameters`` against the
    measured coefficients, each record's mean removed from both (the bias terms are not
    estimated in the frequency domain)."""
    res, meas = {}, {}
    for X, Y in tables:
        model, _ = model_coefficients(parameters, X)
        for c in model.columns:
            y = Y[c].to_numpy(float)
            m = model[c].to_numpy()
            res.setdefault(c, []).append((y - y.mean()) - (m - m.mean()))
            meas.setdefault(c, []).append(y)
    return {c: {**residual_statistics(np.concatenate(res[c]), np.concatenate(meas[c])),
                "n": int(sum(len(r) for r in res[c]))} for c in res}


def recursive_history(recs, tables, design: dict, grid, every: float, final=None) -> dict:
    """Estimates and stds every ``every`` seconds of data, the records' transforms updated
    sample by sample (records one after another; the last row is the batch estimate, ``final``
    where given: the batch's :func:`solve_design`, its std with the block jackknife)."""
    columns = list(tables[0][0].columns) + list(tables[0][1].columns)
    done, rows, elapsed, next_at = [], [], 0.0, every
    for rec, (X, Y) in zip(recs, tables):
        data = np.column_stack([X.to_numpy(float), Y.to_numpy(float)])
        acc = FourierAccumulator(grid, data.shape[1], rec.dt, rec.t[0])
        for k, tk in enumerate(rec.t):
            acc.update(tk, data[k])
            last = rec is recs[-1] and k == len(rec) - 1
            if elapsed + acc.length >= next_at - 1e-9 or last:
                current = {"columns": dict(zip(columns, acc.transforms().T)),
                           "lags": correlated_lags(acc.length, grid)}
                solved = final if last and final is not None else solve_design(done + [current], design, grid)
                rows.append((elapsed + acc.length, solved))
                next_at += every
        done.append({"columns": dict(zip(columns, acc.transforms().T)), "lags": correlated_lags(acc.length, grid)})
        elapsed += acc.length
    return _history_table(rows, design, every)


def _history_table(rows, design: dict, every: float) -> dict:
    """{"every_s", "t_s": [...], "parameters": {name: {"value": [...], "std": [...]}}} of the
    separable design columns (inseparable groups' combinations are in the batch estimate)."""
    out = {"every_s": float(every), "t_s": [float(t) for t, _ in rows], "parameters": {}}
    for coef, (cols, groups) in design.items():
        for j, c in [(j, c) for j, (c, g) in enumerate(zip(cols, groups)) if g is None]:
            out["parameters"][f"{coef}_{c}"] = {"value": [float(s[coef]["theta"][j]) for _, s in rows],
                                                "std": [float(s[coef]["std"][j]) for _, s in rows]}
    return out


def recursive_histories(estimate: Estimate) -> dict:
    """{axis: the recursive history} of an estimate (empty where it has none)."""
    d = estimate.diagnostics
    axes = d.get("axes") or ["lateral"]
    out = {a: axis_diagnostics(d, a).get("recursive") for a in axes}
    return {a: h for a, h in out.items() if isinstance(h, dict)}


def recursive_path(json_path) -> Path:
    """The recursive history's CSV beside an estimate file: EST.json -> EST.recursive.csv."""
    p = Path(json_path)
    return p.with_name((p.stem if p.suffix.lower() == ".json" else p.name) + ".recursive.csv")


def recursive_csv(estimate: Estimate) -> str | None:
    """The recursive histories as CSV (axis, t_s, parameter, value, std; one row per
    parameter per time), or None for an estimate without any."""
    lines = ["axis,t_s,parameter,value,std"]
    for axis, h in recursive_histories(estimate).items():
        for name, series in h["parameters"].items():
            lines += [f"{axis},{t:.6g},{name},{v:.10g},{s:.6g}"
                      for t, v, s in zip(h["t_s"], series["value"], series["std"])]
    return "\n".join(lines) + "\n" if len(lines) > 1 else None
