"""The JSBSim ATTAS with known power terms in its coefficients: a truth for structure
determination (``simulate_jsbsim(nonlinear={"Cn_beta3": K, "Cm_alpha2": K2})``, as the 3-DOF
model's option, and on the longitudinal axis too).

Each term ``C_xN = K`` (N = 2 or 3) adds ``K x^N`` to the coefficient's function
``aero/attas/C``, and each product ``C_x*y = K`` (two different regressors of the axis, e.g.
``Cl_da*dr``) adds ``K x y``: on the lateral axis (Cy, Cl, Cn) x the sideslip ``aero/beta-rad``, the
normalised rates ``aero/attas/p-norm``, ``aero/attas/r-norm`` or the surfaces ``fcs/da-rad``,
``fcs/dr-rad``; on the longitudinal axis (CL, CD, Cm) the angle of attack ``aero/alpha-rad``
(absolute, as the contract's alpha), ``aero/attas/q-norm``, ``fcs/de-rad`` or the Mach number
``velocities/mach`` (a speed-dependent term: ``Cm_alpha*mach``). ``CD_alpha2`` is
a derivative of the contract's model, not an extra term, and is refused. The terms go into a
copy of the aircraft folder that lives for one flight; the package's own ATTAS (or the model
flown) is never changed.
"""

from __future__ import annotations

import contextlib
import shutil
import tempfile
from pathlib import Path

from ..errors import FlightIDError
from ..records import LATERAL_COEFFICIENTS, LONGITUDINAL_COEFFICIENTS
from .jsbsim_model import model_file

#: The JSBSim property of each regressor a term may be a power of, per axis's coefficients.
PROPERTIES = {"beta": "aero/beta-rad", "p": "aero/attas/p-norm", "r": "aero/attas/r-norm", "da": "fcs/da-rad",
              "dr": "fcs/dr-rad"}
LONGITUDINAL_PROPERTIES = {"alpha": "aero/alpha-rad", "q": "aero/attas/q-norm", "de": "fcs/de-rad",
                           "mach": "velocities/mach"}
#: The powers a term may have.
POWERS = (2, 3)


def power_terms(nonlinear: dict) -> list[tuple[str, tuple[str, ...], float]]:
    """(coefficient, the JSBSim properties multiplied, K) of each term ``{"Cn_beta3": K}`` or
    ``{"Cl_da*dr": K}``; a name that is not a coefficient and a regressor of its axis to the
    power 2 or 3, or the product of two different ones, is a one-line error."""
    out = []
    for name, k in nonlinear.items():
        coef, _, x = str(name).partition("_")
        props = PROPERTIES if coef in LATERAL_COEFFICIENTS else \
            LONGITUDINAL_PROPERTIES if coef in LONGITUDINAL_COEFFICIENTS else {}
        factors = x.split("*")
        if len(factors) == 2 and factors[0] != factors[1] and all(f in props for f in factors):
            out.append((coef, tuple(props[f] for f in factors), float(k)))
            continue
        if not props or x[:-1] not in props or not x[-1:].isdigit() or int(x[-1]) not in POWERS:
            raise FlightIDError(f"nonlinear term '{name}' must look like Cn_beta3, Cm_alpha2 or Cl_da*dr (a coefficient, "
                                "a regressor of its axis to the power 2 or 3, or the product of two of them)")
        if name == "CD_alpha2":
            raise FlightIDError("nonlinear term 'CD_alpha2' is a derivative of the contract's model, not an extra term")
        out.append((coef, (props[x[:-1]],) * int(x[-1]), float(k)))
    return out


def nonlinear_xml(text: str, nonlinear: dict) -> str:
    """The aircraft XML ``text`` with the power and product terms ``nonlinear`` ({"Cn_beta3": K})
    added to the sums of its coefficient functions."""
    for coef, props, k in power_terms(nonlinear):
        head = f'<function name="aero/attas/{coef}">'
        start = text.find(head)
        end = text.find("</sum>", start)
        if start < 0 or end < 0:
            raise FlightIDError(f"the JSBSim ATTAS has no sum for {coef} to add a term to")
        factors = " ".join(f"<property>{prop}</property>" for prop in props)
        term = f"  <product> <value> {k!r} </value> {factors} </product>\n    "
        text = text[:end] + term + text[end:]
    return text


@contextlib.contextmanager
def nonlinear_aircraft(nonlinear: dict, model=None):
    """A temporary copy of the aircraft folder (``model`` as :func:`.jsbsim_model.model_file`
    takes it; None: the package's ATTAS) with the power terms added: its path."""
    source = model_file(model).parent
    with tempfile.TemporaryDirectory(prefix="flightid-attas-") as tmp:
        folder = Path(tmp) / source.name
        shutil.copytree(source, folder)
        xml = folder / f"{source.name}.xml"
        xml.write_text(nonlinear_xml(xml.read_text(), nonlinear))
        yield folder


def with_cubic_terms(nonlinear: dict, model, fly):
    """The record ``fly(folder)`` flies in a copy of ``model`` with the power terms, its sidecar
    naming them (``truth_nonlinear``) and the model flown, not the temporary copy."""
    power_terms(nonlinear)  # the names checked before the copy
    with nonlinear_aircraft(nonlinear, model) as folder:
        record = fly(folder)
    record.meta["truth_nonlinear"] = {k: float(v) for k, v in nonlinear.items()}
    source = record.meta["source"].replace(f" ({folder})", "" if model is None else f" ({model})")
    record.meta["source"] = source + ", with power terms " + ", ".join(f"{k} = {v:g}" for k, v in nonlinear.items())
    return record
