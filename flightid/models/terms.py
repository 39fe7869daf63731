"""Model terms beyond the contract's linear ones: expressions over an axis's term variables.

A term is a product of integer powers of the axis's term variables and of their absolute
values (``beta**2``, ``beta*abs(beta)``, ``alpha*r``, ``da*dr``): what stepwise regression
chooses among, what a model file lists per coefficient, and what the output-error models add
to their coefficients (each term times its own parameter ``{coefficient}_{term}``). Products,
powers and ``abs`` are all a JSBSim function can say, so every term exports. Expressions are
parsed (never evaluated as Python) into a canonical form: factors in the order of
:data:`VARIABLES`, ``x*x`` written ``x**2``; a term that is one of the contract's regressor
columns keeps its column name (``alpha**2`` is the longitudinal ``alpha2``).

The compiled models see a term table (:func:`term_table`: per term the powers of each
variable slot and of its absolute value) and :func:`term_sum` adds a coefficient's terms.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass

import numpy as np
import pandas as pd
from numba import njit

from ..atmosphere import GAMMA_R, RHO0, RHO_EXPONENT, T0
from ..coefficients import AXIS_COEFFICIENTS, alpha_at_cg, mach_of, regressor_table, sideslip_at_cg
from ..errors import FlightIDError

#: The term variables of each axis, in canonical order (the slots of :func:`term_sum`):
#: lateral beta, p s/V, r s/V, da, dr and the angle of attack; longitudinal alpha,
#: q cbar/(2V), de, the sideslip and the stabiliser ih (the record's channel, rad: an
#: equation-error variable only, which the compiled linear model does not fly:
#: :data:`RECORD_ONLY`); on both the Mach number (a derived variable, not a
#: contract channel: :func:`flightid.coefficients.mach_of`, in the compiled models the
#: airspeed over the ISA speed of sound at the density). Slots beyond them carry a declared
#: internal state's variables (:mod:`.states`).
VARIABLES = {"lateral": ("beta", "p", "r", "da", "dr", "alpha", "mach"),
             "longitudinal": ("alpha", "q", "de", "beta", "mach", "ih")}
#: Term variables the compiled models have no input for (their slot is zero there): a term in
#: one is fitted by equation error (ls, stepwise) and refused by the flown models.
RECORD_ONLY = {"lateral": (), "longitudinal": ("ih",)}
#: Variable slots of the compiled term table.
SLOTS = 8
#: Highest power of one factor.
MAX_POWER = 4
#: The contract's regressor columns that are terms of their own (column -> canonical term).
CONTRACT_COLUMNS = {"lateral": {"beta": "beta", "p": "p", "r": "r", "da": "da", "dr": "dr"},
                    "longitudinal": {"alpha": "alpha", "alpha2": "alpha**2", "q": "q", "de": "de"}}
#: An empty term table: the linear model.
NO_TERMS = np.zeros((0, 2 * SLOTS))
#: The rows 0, 1, 2 of a derivative matrix as numpy integers, for compiled code to pass to compiled
#: functions: numba types a Python int literal passed there as Literal[int] and compiles the callee
#: once per value; it types an np.int64 as int64, so one compilation serves every row.
ROWS = (np.int64(0), np.int64(1), np.int64(2))


@dataclass(frozen=True)
class Term:
    """One term: its canonical name and, per variable, (power, power of the absolute value)."""

    name: str
    factors: tuple  # ((variable, power, abs power), ...) in canonical order

    @property
    def variables(self) -> tuple[str, ...]:
        return tuple(v for v, _, _ in self.factors)

    def values(self, table) -> np.ndarray:
        """The term on a table of the variables ({name: array} or a DataFrame)."""
        out = None
        for v, e, a in self.factors:
            x = np.asarray(table[v], dtype=float)
            f = x ** e * np.abs(x) ** a if a else x ** e
            out = f if out is None else out * f
        return out

    def slope(self, table, variable: str) -> np.ndarray:
        """The term's derivative by ``variable`` on a table of the variables: d(x^e |x|^a)/dx
        = e x^(e-1) |x|^a + a x^e |x|^(a-1) sign(x) times the other factors (0 where the term
        does not hold ``variable``; at x = 0 abs's kink counts as 0, as in :func:`term_tangent`)."""
        if variable not in self.variables:
            return np.zeros(len(np.asarray(table[self.variables[0]])))
        out = 1.0
        for v, e, a in self.factors:
            x = np.asarray(table[v], dtype=float)
            if v != variable:
                out = out * (x ** e * np.abs(x) ** a)
                continue
            d = e * x ** (e - 1) * np.abs(x) ** a if e else 0.0
            out = out * (d + (a * x ** e * np.abs(x) ** (a - 1) * np.sign(x) if a else 0.0))
        return np.asarray(out, dtype=float)


def _factors(node, names, what) -> dict:
    """{variable: [power, abs power]} of an expression node (products, powers, abs)."""
    bad = FlightIDError(f"unknown term expression '{what}': a term is a product of powers of "
                        f"{', '.join(names)} and abs() of them (e.g. 'beta*abs(beta)', 'alpha**2')")
    if isinstance(node, ast.Name):
        if node.id not in names:
            raise FlightIDError(f"unknown term expression '{what}': '{node.id}' is none of {', '.join(names)}")
        return {node.id: [1, 0]}
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "abs" \
            and len(node.args) == 1 and not node.keywords and isinstance(node.args[0], ast.Name):
        inner = _factors(node.args[0], names, what)
        return {v: [0, e] for v, (e, _) in inner.items()}
    if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Mult):
        left, right = _factors(node.left, names, what), _factors(node.right, names, what)
        for v, (e, a) in right.items():
            acc = left.setdefault(v, [0, 0])
            acc[0] += e
            acc[1] += a
        return left
    if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Pow) and isinstance(node.right, ast.Constant) \
            and isinstance(node.right.value, int) and not isinstance(node.right.value, bool) \
            and 1 <= node.right.value <= MAX_POWER:
        base = _factors(node.left, names, what)
        if len(base) != 1:
            raise bad
        return {v: [e * node.right.value, a * node.right.value] for v, (e, a) in base.items()}
    raise bad


def parse_term(expression: str, axis: str, extra_variables=()) -> Term:
    """The canonical :class:`Term` of ``expression`` on ``axis`` (``extra_variables``: a declared
    state's variables); anything but products, integer powers and abs() of the axis's variables
    is a one-line FlightIDError naming the expression."""
    if axis not in VARIABLES:
        raise FlightIDError(f"axis must be lateral or longitudinal, got {axis!r}")
    names = tuple(dict.fromkeys(VARIABLES[axis] + tuple(extra_variables)))
    text = str(expression).strip()
    if axis == "longitudinal" and text == "alpha2":
        text = "alpha**2"
    try:
        node = ast.parse(text.replace("^", "**"), mode="eval").body
    except SyntaxError:
        raise FlightIDError(f"unknown term expression '{expression}': not an expression") from None
    powers = _factors(node, names, expression)
    factors = []
    for v in names:
        e, a = powers.get(v, (0, 0))
        if e + a > MAX_POWER:
            raise FlightIDError(f"unknown term expression '{expression}': {v} to a power above {MAX_POWER}")
        if e or a:
            factors.append((v, e, a))
    name = "*".join(_factor_name(v, e, a) for v, e, a in factors)
    for column, canonical in CONTRACT_COLUMNS[axis].items():
        if name == canonical:
            name = column
    return Term(name, tuple(factors))


def _factor_name(v: str, e: int, a: int) -> str:
    parts = ([v if e == 1 else f"{v}**{e}"] if e else []) + ([f"abs({v})" if a == 1 else f"abs({v})**{a}"] if a else [])
    return "*".join(parts)


def is_contract_column(name: str, axis: str) -> bool:
    """A term that is one of the contract's regressor columns (a linear derivative's)."""
    return name in CONTRACT_COLUMNS[axis]


def term_table(terms, axis: str, extra_variables=()) -> np.ndarray:
    """(k, 2 SLOTS) table of :func:`term_sum`: per term the power of each variable slot, then
    the power of its absolute value (slots in the order of :data:`VARIABLES`, then ``extra_variables``)."""
    names = tuple(dict.fromkeys(VARIABLES[axis] + tuple(extra_variables)))
    if len(names) > SLOTS:
        raise FlightIDError(f"at most {SLOTS} term variables, got {len(names)}")
    T = np.zeros((len(terms), 2 * SLOTS))
    for k, term in enumerate(terms):
        for v, e, a in term.factors:
            T[k, names.index(v)] = e
            T[k, SLOTS + names.index(v)] = a
    return T


#: sqrt(gamma R T0): the ISA sea-level speed of sound (m/s), and the power of rho/rho0 that
#: scales it at the ISA altitude of a density (:func:`flightid.atmosphere.speed_of_sound_from_density`).
_A0, _A_POWER = float(np.sqrt(GAMMA_R * T0)), 0.5 / RHO_EXPONENT


@njit(cache=True)
def mach_at_density(V, rho):
    """The Mach number of the airspeed V (m/s) at the ISA altitude of the density rho: the
    compiled models' Mach term variable."""
    return V / (_A0 * (rho / RHO0) ** _A_POWER)


@njit(cache=True)
def _power(x, e):
    out = 1.0
    for _ in range(e):
        out *= x
    return out


@njit(cache=True)
def _term_value(T, k, z):
    """Term k of the term table ``T`` at the variable values ``z``."""
    v = 1.0
    for j in range(SLOTS):
        e, a = int(T[k, j]), int(T[k, SLOTS + j])
        if e:
            v *= _power(z[j], e)
        if a:
            v *= _power(abs(z[j]), a)
    return v


@njit(cache=True)
def term_sum(D, row, first, T, z):
    """sum_k D[row, first + k] * term_k(z) of the term table ``T`` (:func:`term_table`) at the
    variable values ``z`` (SLOTS)."""
    s = 0.0
    for k in range(T.shape[0]):
        w = D[row, first + k]
        if w == 0.0:
            continue
        s += w * _term_value(T, k, z)
    return s


@njit(cache=True)
def term_tangent(D, first, T, z, vals, G):
    """The terms' values ``vals`` (k) at ``z`` and, per row of ``D`` (the coefficients), the
    gradient ``G`` (rows, SLOTS) of :func:`term_sum` by the variable slots: d(x^e |x|^a)/dx
    = e x^(e-1) |x|^a + a x^e |x|^(a-1) sign(x) (0 at x = 0 where a power is 1: abs's kink
    taken as central differences see it)."""
    G[:, :] = 0.0
    for k in range(T.shape[0]):
        vals[k] = _term_value(T, k, z)
        for j in range(SLOTS):
            e, a = int(T[k, j]), int(T[k, SLOTS + j])
            if e + a == 0:
                continue
            # the term without this factor, times the factor's derivative
            rest = 1.0
            for m in range(SLOTS):
                if m != j:
                    rest *= _power(z[m], int(T[k, m])) * _power(abs(z[m]), int(T[k, SLOTS + m]))
            sign = 1.0 if z[j] > 0 else -1.0 if z[j] < 0 else 0.0
            d = 0.0
            if e:
                d += e * _power(z[j], e - 1) * _power(abs(z[j]), a)
            if a:
                d += a * _power(z[j], e) * _power(abs(z[j]), a - 1) * sign
            for row in range(D.shape[0]):
                G[row, j] += D[row, first + k] * rest * d


def model_from_parameters(names, axis: str, extra_variables=()) -> dict[str, tuple[str, ...]]:
    """{coefficient: its terms} of an axis from parameter names ``{coef}_{term}`` (an
    estimate's), intercepts left out; names of other coefficients or not terms are ignored."""
    out = {c: [] for c in AXIS_COEFFICIENTS[axis]}
    for name in names:
        coef, _, x = name.partition("_")
        if coef in out and x != "0":
            try:
                out[coef].append(parse_term(x, axis, extra_variables).name)
            except FlightIDError:
                continue
    return {c: tuple(dict.fromkeys(ts)) for c, ts in out.items()}


#: The term variables that are not regressor-table columns of their axis, and how each is had
#: from a record (the other axis's flow angle at the CG, the Mach number, the stabiliser's channel).
_DERIVED = {"lateral": {"alpha": alpha_at_cg, "mach": mach_of},
            "longitudinal": {"beta": sideslip_at_cg, "mach": mach_of, "ih": lambda rec: rec["ih"]}}


def variable_table(rec, axis: str, terms) -> dict:
    """The term variables of one record that the :class:`Term` s ``terms`` need: the regressor
    table's columns and the derived ones (:data:`_DERIVED`); a missing channel is a one-line error."""
    table = regressor_table(rec, axis=axis)
    for other, of in _DERIVED[axis].items():
        user = next((t.name for t in terms if other in t.variables), None)
        if user is None:
            continue
        if other != "mach" and not rec.has(other):
            raise FlightIDError(f"{rec.name}: channel '{other}' missing, needed for the term '{user}'")
        table[other] = of(rec)
    return table


def _records(records) -> list:
    return list(records) if isinstance(records, (list, tuple)) else [records]


def term_columns(records, axis: str, names, extra_variables=()) -> pd.DataFrame:
    """The values of the terms ``names`` (expressions) on the records, stacked, one column per
    term (named canonically); a record lacking a channel a term needs is a one-line error."""
    terms = [parse_term(x, axis, extra_variables) for x in names]
    parts = [pd.DataFrame({t.name: t.values(table) for t in terms})
             for table in (variable_table(rec, axis, terms) for rec in _records(records))]
    return pd.concat(parts, ignore_index=True)


def term_slopes(records, axis: str, names, variable: str) -> pd.DataFrame:
    """The derivatives by the term variable ``variable`` of the terms ``names`` on the records,
    stacked, one column per term (:meth:`Term.slope`)."""
    terms = [parse_term(x, axis) for x in names]
    if variable not in VARIABLES[axis]:
        raise FlightIDError(f"{variable!r} is not a term variable of the {axis} axis ({', '.join(VARIABLES[axis])})")
    parts = [pd.DataFrame({t.name: t.slope(table, variable) for t in terms})
             for table in (variable_table(rec, axis, terms) for rec in _records(records))]
    return pd.concat(parts, ignore_index=True)
