"""The JSBSim ATTAS with known cubic terms in its lateral coefficients: a truth for structure
determination (``simulate_jsbsim(nonlinear={"Cn_beta3": K})``, as the 3-DOF model's option).

Each term ``C_x3 = K`` adds ``K x^3`` to the coefficient's function ``aero/attas/C`` (x the
sideslip ``aero/beta-rad``, the normalised rates ``aero/attas/p-norm``, ``aero/attas/r-norm``
or the surfaces ``fcs/da-rad``, ``fcs/dr-rad``) in a copy of the aircraft folder that lives
for one flight; the package's own ATTAS (or the model flown) is never changed.
"""

from __future__ import annotations

import contextlib
import shutil
import tempfile
from pathlib import Path

from ..errors import FlightIDError
from .jsbsim_model import model_file
from .lateral import cubic_matrix

#: The JSBSim property of each lateral regressor.
PROPERTIES = {"beta": "aero/beta-rad", "p": "aero/attas/p-norm", "r": "aero/attas/r-norm", "da": "fcs/da-rad",
              "dr": "fcs/dr-rad"}


def nonlinear_xml(text: str, nonlinear: dict) -> str:
    """The aircraft XML ``text`` with the cubic terms ``nonlinear`` ({"Cn_beta3": K}) added to
    the sums of its lateral coefficient functions."""
    cubic_matrix(nonlinear)  # the names checked: one-line errors as the 3-DOF model gives them
    for name, k in nonlinear.items():
        coef, x = name.split("_", 1)
        prop = PROPERTIES[x[:-1]]
        head = f'<function name="aero/attas/{coef}">'
        start = text.find(head)
        end = text.find("</sum>", start)
        if start < 0 or end < 0:
            raise FlightIDError(f"the JSBSim ATTAS has no sum for {coef} to add {name} to")
        term = (f"  <product> <value> {float(k)!r} </value> <property>{prop}</property> "
                f"<property>{prop}</property> <property>{prop}</property> </product>\n    ")
        text = text[:end] + term + text[end:]
    return text


@contextlib.contextmanager
def nonlinear_aircraft(nonlinear: dict, model=None):
    """A temporary copy of the aircraft folder (``model`` as :func:`.jsbsim_model.model_file`
    takes it; None: the package's ATTAS) with the cubic terms added: its path."""
    source = model_file(model).parent
    with tempfile.TemporaryDirectory(prefix="flightid-attas-") as tmp:
        folder = Path(tmp) / source.name
        shutil.copytree(source, folder)
        xml = folder / f"{source.name}.xml"
        xml.write_text(nonlinear_xml(xml.read_text(), nonlinear))
        yield folder


def with_cubic_terms(nonlinear: dict, model, fly):
    """The record ``fly(folder)`` flies in a copy of ``model`` with the cubic terms, its sidecar
    naming them (``truth_nonlinear``) and the model flown, not the temporary copy."""
    with nonlinear_aircraft(nonlinear, model) as folder:
        record = fly(folder)
    record.meta["truth_nonlinear"] = {k: float(v) for k, v in nonlinear.items()}
    source = record.meta["source"].replace(f" ({folder})", "" if model is None else f" ({model})")
    record.meta["source"] = source + ", with cubic terms " + ", ".join(f"{k} = {v:g}" for k, v in nonlinear.items())
    return record
