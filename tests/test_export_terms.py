"""flightid export of estimates beyond the contract's linear models: a model file's terms.

Truth checked against: a JSBSim ATTAS record flown with a known ``K beta |beta|`` in its Cn,
the term written into a copy of the package's ATTAS here (not by the exporter); ls with the
model file estimates K, the export writes it as a JSBSim function, and the exported model
flown on the record's surfaces gives the record back, where the linear model's export of the
same record does not.
"""

from __future__ import annotations

import shutil

import numpy as np
import pytest

import flightid
from flightid.errors import FlightIDError
from flightid.estimators import make_estimator
from flightid.manoeuvres import preset, replay
from flightid.records import LATERAL_PARAMETERS, Estimate
from flightid.report.proof import proof_of_match
from flightid.simulation.jsbsim import simulate_jsbsim, truth_derivatives
from flightid.simulation.jsbsim_fdm import new_fdm, trim_level_flight
from flightid.simulation.jsbsim_model import model_file
from flightid.simulation.jsbsim_playback import playback

#: The known term: Cn gets K beta |beta| (K of the order of Cn_beta / |beta|max: a tenth of Cn).
K = 3.0
CHANNELS = ("V", "alpha", "beta", "p", "q", "r", "phi", "theta", "psi", "ax", "ay", "az", "h")
#: The sampling of the round trip: the integration rate, so the replayed surfaces are the flown ones.
RATES = dict(rate_hz=125.0, integration_hz=125.0)
SPEC = {"axis": "lateral", "terms": {"Cn": ["beta", "p", "r", "da", "dr", "beta*abs(beta)"]}}


def attas_with_term(folder, k: float = K):
    """A copy of the package's ATTAS whose Cn function adds ``k beta |beta|``."""
    dst = folder / "ATTAS"
    shutil.copytree(model_file(None).parent, dst)
    xml = dst / "ATTAS.xml"
    text = xml.read_text()
    start = text.index('<function name="aero/attas/Cn">')
    end = text.index("</sum>", start)
    term = (f"  <product> <value> {k!r} </value> <property>aero/beta-rad</property> "
            "<abs> <property>aero/beta-rad</property> </abs> </product>\n    ")
    xml.write_text(text[:end] + term + text[end:])
    return dst


def _worst(record, flown) -> tuple[float, str]:
    return max((float(np.max(np.abs(record[c] - flown[c])) / np.ptp(record[c])), c) for c in CHANNELS)


def test_a_model_file_term_estimated_by_ls_exports_and_flies(tmp_path):
    """K beta|beta| in the true Cn: ls with the model file finds K; the export flies the record
    within 1 % of every channel's excursion (measured: 0.03 %), the linear model's export of
    the same record misses by over 1 % (measured: 7 %, theta); proof of match flies the term too."""
    rec = simulate_jsbsim(preset("case5"), 160.0, model=attas_with_term(tmp_path), **RATES)
    with pytest.warns(Warning, match="highly correlated"):
        est = make_estimator("ls", model=SPEC).fit(rec)
    assert est.parameters["Cn_beta*abs(beta)"]["value"] == pytest.approx(K, rel=1e-3)
    worst, proof = {}, {}
    for label, e in (("terms", est), ("linear", make_estimator("ls").fit(rec))):
        model = flightid.export([e], tmp_path / label, records=[rec], base="ATTAS")
        flown = simulate_jsbsim(replay(rec), 160.0, model=model.root, **RATES)
        worst[label] = _worst(rec, flown)[0]
        proof[label] = proof_of_match(model.root, [rec], figures=False)
    assert worst["terms"] < 0.01 and worst["linear"] > 0.01 > 10 * worst["terms"], worst
    # proof of match flies the exported term too: the Dutch roll's margin 0.998 and beta's Theil's U
    # 4e-5 with it (measured), 0.44 and 0.051 for the linear model's export
    margin = {k: p.table.set_index("test").loc["dutch_roll", "margin"] for k, p in proof.items()}
    beta_u = {k: p.theil[rec.name]["beta"] for k, p in proof.items()}
    assert margin["terms"] > 0.95 > 0.6 > margin["linear"] and beta_u["terms"] < 1e-3 < 0.01 < beta_u["linear"]
    text = (tmp_path / "terms" / "aircraft" / model.name / f"{model.name}.xml").read_text()
    assert ('<property>aero/derivatives/Cn_beta_x_abs_beta</property> <property>aero/beta-rad</property> '
            '<abs> <property>aero/beta-rad</property> </abs>') in text


def test_powers_and_products_are_written_as_jsbsim_functions(tmp_path):
    """Each factor as <pow>/<abs> of the contract's regressor properties; a term of one
    condition is zero at another that does not have it; a state's parameter is refused."""
    recs = [simulate_jsbsim(preset("case1"), kts, duration=1.0) for kts in (160.0, 200.0)]
    ests = [Estimate("truth", {k: {"value": v, "std": 0.001} for k, v in truth_derivatives(kts).items()}, r.name)
            for r, kts in zip(recs, (160.0, 200.0))]
    ests[0].parameters["Cl_abs(beta)**2*p"] = {"value": 0.5, "std": 0.1}
    ests[0].parameters["Cy_beta**3"] = {"value": -2.0, "std": 0.1}
    model = flightid.export(ests, tmp_path / "m", records=recs, base="ATTAS")
    text = model.xml.read_text()
    assert ("<property>aero/derivatives/Cl_abs_beta_pow2_x_p</property> <pow> <abs> <property>aero/beta-rad"
            "</property> </abs> <value> 2 </value> </pow> <property>aero/flightid/p-norm</property>") in text
    assert "<pow> <property>aero/beta-rad</property> <value> 3 </value> </pow>" in text
    (slow, fast) = model.metadata["conditions"]
    assert slow["derivatives"]["Cy_beta**3"]["value"] == -2.0
    assert fast["derivatives"]["Cy_beta**3"]["value"] == 0.0 and fast["derivatives"]["Cy_beta**3"]["source"] == "zero"
    odd = ests[1]
    odd.parameters["Cm_x"] = {"value": 0.1, "std": 0.01}  # a term of a state's variable
    with pytest.raises(FlightIDError, match="no term for Cm_x"):
        flightid.export([odd], tmp_path / "d", records=[recs[1]], base="ATTAS")
    odd.parameters = {k: v for k, v in odd.parameters.items() if k != "Cm_x"}
    odd.parameters["Cl_p*abs(beta)**2"] = {"value": 0.5, "std": 0.1}
    with pytest.raises(FlightIDError, match=r"is spelled Cl_abs\(beta\)\*\*2\*p"):
        flightid.export([odd], tmp_path / "e", records=[recs[1]], base="ATTAS")
    assert set(LATERAL_PARAMETERS) <= set(slow["derivatives"])


def _grid_estimate(record, kts: float, alt: float) -> Estimate:
    """The ATTAS truth at ``kts``, scaled by an altitude factor: a truth that varies along
    both EAS and altitude (the ATTAS's own tables are against EAS alone)."""
    scale = 1.0 + alt / 100000.0
    return Estimate("truth", {k: {"value": v * scale, "std": 0.001} for k, v in truth_derivatives(kts).items()},
                    record.name)


def test_conditions_on_an_eas_altitude_grid_become_2d_tables(tmp_path):
    """160 and 200 kn at 10,000 and 20,000 ft: 2-D tables (rows EAS, columns altitude) that
    JSBSim trimmed at 180 kn, 15,000 ft interpolates bilinearly; three of the four corners are
    a one-line error naming the missing one."""
    grid = [(kts, alt) for kts in (160.0, 200.0) for alt in (10000.0, 20000.0)]
    recs = [simulate_jsbsim(preset("case1"), kts, altitude_ft=alt, duration=1.0) for kts, alt in grid]
    ests = [_grid_estimate(r, kts, alt) for r, (kts, alt) in zip(recs, grid)]
    model = flightid.export(ests, tmp_path / "m", records=recs)
    sched = model.metadata["schedule"]
    assert (sched["property"], sched["column_property"]) == ("velocities/ve-kts", "position/h-sl-ft")
    assert sched["breakpoints"] == [160.0, 200.0] and sched["column_breakpoints"] == [10000.0, 20000.0]
    fdm = new_fdm(1.0 / 125.0, [], model.xml.parent)
    trim_level_flight(fdm, 180.0, 15000.0)
    mid = {k: 0.5 * (truth_derivatives(160.0)[k] + truth_derivatives(200.0)[k]) * 1.15 for k in truth_derivatives(180.0)}
    for k, v in mid.items():
        assert fdm[f"aero/derivatives/{k}"] == pytest.approx(v, rel=1e-6, abs=1e-9), k
    assert truth_derivatives(180.0, 15000.0, model.root) == pytest.approx(mid, rel=1e-9, abs=1e-12)
    flown = simulate_jsbsim(preset("case1"), 180.0, altitude_ft=15000.0, duration=1.0, model=model.root)
    assert flown.meta["truth_at_trim"] == pytest.approx(mid, rel=1e-9, abs=1e-12)
    with pytest.raises(FlightIDError, match=r"no estimate at 200.0 kn EAS at 20000 ft \(add those points"):
        flightid.export(ests[:3], tmp_path / "n", records=recs[:3])


def test_a_stall_model_exports_as_a_jsbsim_system_and_flies_the_stall(tmp_path):
    """The JSBSim ATTAS's qstall with Kirchhoff's separation on (alpha to 15 deg): an estimate
    with the stall's parameters (here the truth) exports the separation as a lag on the static
    separated share; flown with the switch on it gives the record back (measured: 0.000 % at
    125 Hz; oem's stall estimate: 0.27 % at 25 Hz), the attached-flow export misses it."""
    rec = simulate_jsbsim(preset("qstall"), 160.0, stall=True, **RATES)
    truth = rec.meta["truth"]
    stall = {k: truth[k] for k in ("CD_sep", "Cm_sep", "x_a1", "x_alpha_star", "x_tau1", "x_tau2")}
    linear = {k: {"value": v, "std": 0.001} for k, v in truth_derivatives(160.0).items() if k[:2] in ("CL", "CD", "Cm")}
    worst = {}
    for label, params in (("stall", {**linear, **{k: {"value": v, "std": 0.01} for k, v in stall.items()}}),
                          ("attached", linear)):
        model = flightid.export([Estimate("truth", params, rec.name)], tmp_path / label, records=[rec], base="ATTAS")
        flown = simulate_jsbsim(replay(rec), 160.0, model=model.root, stall=label == "stall", **RATES)
        worst[label] = max(float(np.max(np.abs(rec[c] - flown[c])) / np.ptp(rec[c])) for c in ("V", "alpha", "q", "theta", "az"))
        if label == "stall":
            assert flown.meta["truth"]["x_tau1"] == stall["x_tau1"]
            assert model.metadata["stall"]["parameters"]["x_a1"]["value"] == stall["x_a1"]
            assert "<lag_filter" in model.xml.read_text()
            played = playback(model.root, rec).record  # proof of match's flight: the stall switched on
            assert np.max(np.abs(played["alpha"] - rec["alpha"])) < 0.02 * np.ptp(rec["alpha"])
    assert worst["stall"] < 0.01 < worst["attached"], worst
    with pytest.raises(FlightIDError, match="its stall model lacks a value for x_alpha_star, x_tau1, x_tau2, CD_sep, Cm_sep"):
        flightid.export([Estimate("truth", {**linear, "x_a1": {"value": 28.0}}, rec.name)], tmp_path / "bad",
                        records=[rec], base="ATTAS")
