"""flightid export of the stabiliser's CL_ih, Cm_ih (the stall model's ih input): the exported
aircraft reads ih from its stabiliser property, the proof of match's playback feeds it from the
record, and an export without them is the one it was.

Truths checked against: JSBSim's own evaluation of the exported functions at one state with two
values of ih (the increment is CL_ih ih, Cm_ih ih); the same model without ih terms flown on the
record whose elevator carries the stabiliser's effect (CL_ih, Cm_ih = k CL_de, k Cm_de, CD_de 0:
ih is then an elevator of k ih, so both flights are one flight).
"""

from __future__ import annotations

import difflib

import jsbsim
import numpy as np
import pytest

import flightid
from flightid.manoeuvres import preset
from flightid.records import Estimate
from flightid.simulation.jsbsim import simulate_jsbsim, truth_derivatives
from flightid.simulation.jsbsim_model import STABILISER_PROPERTY
from flightid.simulation.jsbsim_playback import playback

IH = {"CL_ih": 0.4, "Cm_ih": -1.5}
#: The stabiliser as an elevator of K ih (the playback test's exact equivalence).
K = 0.5


@pytest.fixture(scope="module")
def record():
    """The JSBSim ATTAS's elevator 3-2-1-1 at 160 kn with a stabiliser channel: 1 deg
    trailing edge down from 2 s on, ramped over 1 s, about a trim of -1 deg."""
    rec = simulate_jsbsim(preset("elv3211"), 160.0, duration=8.0, rate_hz=25.0, integration_hz=50.0)
    ih = np.radians(-1.0 + np.clip(rec.t - 2.0, 0.0, 1.0))
    return rec.with_channels(ih=ih)


def _derivatives(**changes) -> dict:
    values = {**truth_derivatives(160.0), **changes}
    return {k: {"value": v, "std": 0.001} for k, v in values.items()}


def test_an_estimate_with_cl_ih_cm_ih_exports_and_jsbsim_adds_them(record, tmp_path):
    """The export writes CL_ih ih and Cm_ih ih against fcs/ih-rad (0 as loaded, said in the
    metadata and the header); JSBSim evaluates the increments at one state to 1e-6 relative."""
    model = flightid.export([Estimate("truth", _derivatives(**IH), record.name)], tmp_path / "m", records=[record])
    meta = model.metadata["stabiliser"]
    assert meta["property"] == STABILISER_PROPERTY == "fcs/ih-rad" and "0 as loaded" in meta["meaning"]
    assert model.metadata["conditions"][0]["derivatives"]["Cm_ih"]["value"] == IH["Cm_ih"]
    text = model.xml.read_text()
    assert f'<property value="0.0">{STABILISER_PROPERTY}</property>' in text and "<note> Stabiliser:" in text
    fdm = jsbsim.FGFDMExec(str(model.root))
    fdm.set_debug_level(0)
    fdm.load_model(model.name)
    fdm["ic/h-sl-ft"], fdm["ic/vc-kts"], fdm["ic/alpha-rad"] = 10000.0, 160.0, 0.05
    coefficients = []
    for ih in (0.0, 0.02):
        fdm[STABILISER_PROPERTY] = ih
        fdm.run_ic()  # the functions evaluated at the initial state, not integrated: one state
        coefficients.append((fdm["aero/flightid/CL"], fdm["aero/flightid/Cm"], fdm["aero/flightid/CD"]))
    (cl0, cm0, cd0), (cl1, cm1, cd1) = coefficients
    assert cm1 - cm0 == pytest.approx(IH["Cm_ih"] * 0.02, rel=1e-6)
    assert cl1 - cl0 == pytest.approx(IH["CL_ih"] * 0.02, rel=1e-6)
    assert cd1 == pytest.approx(cd0, abs=1e-12)


def test_an_export_without_ih_is_unchanged_by_it(record, tmp_path):
    """Without CL_ih, Cm_ih nothing of the stabiliser is written (no property, no note, no
    metadata entry): the ih export is the other one with lines inserted, none changed."""
    plain = flightid.export([Estimate("truth", _derivatives(), record.name)], tmp_path / "a", records=[record])
    with_ih = flightid.export([Estimate("truth", _derivatives(**IH), record.name)], tmp_path / "b", records=[record])
    a, b = plain.xml.read_text(), with_ih.xml.read_text()
    assert "ih-rad" not in a and "stabiliser" not in plain.metadata and "Stabiliser" not in a
    ops = difflib.SequenceMatcher(None, a.splitlines(), b.splitlines(), autojunk=False).get_opcodes()
    assert {op for op, *_ in ops} == {"equal", "insert"}
    inserted = [line for op, _, _, j0, j1 in ops if op == "insert" for line in b.splitlines()[j0:j1]]
    assert any("CL_ih" in line for line in inserted) and any(STABILISER_PROPERTY in line for line in inserted)


def test_the_playback_feeds_the_records_ih(record, tmp_path):
    """The proof of match's flight sets fcs/ih-rad from the record (before the trim, then at each
    step): the model with CL_ih, Cm_ih = K CL_de, K Cm_de on the record flies as the model
    without them on the record whose elevator is de + K (ih - ih0), to the two trims'
    convergence (JSBSim's trim tolerance: alpha a few 1e-6 rad apart, the airspeed then drifts
    apart by a few 1e-4 of its range in 8 s); with ih held it does not."""
    base = dict(CD_de=0.0)
    d = truth_derivatives(160.0)
    ih_model = flightid.export([Estimate("truth", _derivatives(**base, CL_ih=K * d["CL_de"], Cm_ih=K * d["Cm_de"]),
                                         record.name)], tmp_path / "ih", records=[record])
    de_model = flightid.export([Estimate("truth", _derivatives(**base), record.name)], tmp_path / "de", records=[record])
    moved = record.with_channels(de=record["de"] + K * (record["ih"] - record["ih"][0]))
    held = record.with_channels(ih=np.full(len(record), record["ih"][0]))
    fed, elevator, still = (playback(m.root, r).record for m, r in
                            ((ih_model, record), (de_model, moved), (ih_model, held)))
    for c in ("alpha", "q", "theta", "V", "az"):
        assert np.max(np.abs(fed[c] - elevator[c])) < 1e-3 * np.ptp(elevator[c]), c
    assert np.max(np.abs(fed["alpha"] - still["alpha"])) > 0.1 * np.ptp(fed["alpha"])
    assert np.max(np.abs(fed["theta"] - still["theta"])) > 0.3 * np.ptp(fed["theta"])
