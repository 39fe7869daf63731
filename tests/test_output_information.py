"""Each output's share of output error's Fisher information and the rule on an output that
outweighs the others (:mod:`flightid.estimators.output_information`), on the plain transport
(:mod:`flightid.simulation.independent.transport` without vane dynamics, upwash or unmodelled
terms: a nearly right model) at 2 % noise, its height noiseless or noisy. Truth from the
sidecar, which the estimator never reads."""

from __future__ import annotations

import numpy as np
import pytest

from flightid.estimators.output_error import OutputError
from flightid.records import FlightRecord
from flightid.simulation.independent.transport import transport_record

PLAIN = dict(upwash=0.0, sidewash=0.0, boom_bending=0.0, vane_hz=25.0, vane_damping=0.7, nonlinear={})
STRONG = ("CL_0", "CL_alpha", "CL_de", "CD_0", "Cm_0", "Cm_alpha", "Cm_q", "Cm_de")
NO_H = ["V", "alpha", "q", "theta", "ax", "az", "qdot"]


@pytest.fixture(scope="module")
def noisy():
    return transport_record("longitudinal", noise_pct=2.0, inputs="held", **PLAIN)


@pytest.fixture(scope="module")
def clean_h(noisy):
    data = noisy.data.copy()
    data["h"] = transport_record("longitudinal", inputs="held", **PLAIN)["h"]
    return FlightRecord(data, noisy.meta, "clean altimeter")


@pytest.fixture(scope="module")
def fits(clean_h):
    return OutputError(axis="longitudinal").fit(clean_h), OutputError(axis="longitudinal", outputs=NO_H).fit(clean_h)


def test_a_clean_altimeter_beside_a_nearly_right_model_is_reported(clean_h, fits):
    """h's residual variance is tiny (measured std 7e-8 m), so it carries all the information
    (measured share 1.000, lag-1 0.956) and five strong derivatives come out "not identifiable":
    the estimate warns, names h and the refit without it, which determines every strong
    derivative within 3 std (measured RMS z 0.69)."""
    est, refit = fits
    d, truth = est.diagnostics, clean_h.meta["truth"]
    fit = d["outputs_fit"]
    assert d["dominant_outputs"] == ["h"]
    assert fit["h"]["information_share"] > 0.99 and fit["h"]["lag1_autocorrelation"] > 0.95
    for p in STRONG:  # each derivative's shares sum to 1 over the outputs
        assert sum(d["information_share"][o][p] for o in fit) == pytest.approx(1.0, abs=1e-9)
    warning = next(w for w in est.warnings if w.startswith("output h carries"))
    assert "--outputs " + ",".join(NO_H) in warning
    assert sum(not est.parameters[p].get("identifiable", True) for p in STRONG) >= 3
    z = [(refit.value(p) - truth[p]) / refit.std(p) for p in STRONG]
    assert "dominant_outputs" not in refit.diagnostics and max(map(abs, z)) < 3.0, z


def test_a_noisy_altimeter_is_not_reported(noisy):
    """With 2 % noise on h too, no output carries most of the information (measured: V 0.35,
    h 0.25) and the rule is silent."""
    est = OutputError(axis="longitudinal").fit(noisy)
    fit = est.diagnostics["outputs_fit"]
    assert "dominant_outputs" not in est.diagnostics
    assert not any(w.startswith("output ") and "carries" in w for w in est.warnings)
    shares = {o: f["information_share"] for o, f in fit.items()}
    assert max(shares.values()) < 0.5 and shares["h"] < 0.4, shares
    assert np.isclose(sum(shares.values()), 1.0)


def test_the_report_names_the_output_in_its_disagreement_section(fits, tmp_path):
    from flightid.report import compare

    est, refit = fits
    md = compare({"oem": est, "oem without h": refit}, output_dir=tmp_path / "r", figures=False).markdown.read_text()
    section = md[md.index("## Method disagreement"):md.index("## Warnings")]
    assert "oem: output h carries 100% of the derivatives' Fisher information" in section
    assert "--outputs " + ",".join(NO_H) in section and "oem without h: output" not in section
    params = md[md.index("## Parameter estimates"):md.index("## Method disagreement")]
    assert params.count("resting on output h alone") == 1  # oem's std, not the refit's
