"""Validation of identified models on manoeuvres they were not fitted to (flightid.validation,
``flightid validate``, ``[validation]`` of a run) and the report's method-disagreement section.

The records come from the independent simulator (flightid.simulation.independent.lateral): one manoeuvre to
fit on, another, with other inputs and another noise seed, to validate on."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from flightid.simulation.independent import lateral as sim
from conftest import ACCEL_POSITION, MOMENT_REFERENCE, independent_inputs
from flightid import FlightIDError, validate
from flightid.estimators import LeastSquares, OutputError
from flightid.records import Estimate, FlightRecord
from flightid.noise import add_noise
from flightid.runs import Config, run
from flightid.statistics import theil_inequality
from test_importers import needs_attas

REPO = Path(__file__).resolve().parents[1]
HELD_AILERON = sim.multistep((1, 1, -1, -1), 0.8, 0.025, 1.0, 0.1)
HELD_RUDDER = sim.multistep((-2, 2), 1.0, 0.025, 6.0, 0.1)


def _record(inputs, seed, name):
    clean = sim.independent_record(sim.default_aircraft(), sim.default_derivatives(), inputs, duration=15.0,
                                   accel_position=ACCEL_POSITION, moment_reference=MOMENT_REFERENCE,
                                   pitch_rate_amplitude=0.01, name=name)
    return add_noise(clean, 2.0, seed)


@pytest.fixture(scope="module")
def fitted():
    """Records to fit on and to validate on, and the oem and ls estimates of the first."""
    fit = _record(independent_inputs, 1, "fit")
    held = _record(lambda t: (HELD_AILERON(t), HELD_RUDDER(t)), 2, "held")
    return fit, held, OutputError().fit(fit), LeastSquares().fit(fit)


@pytest.mark.usefixtures("no_pixels")
def test_theil_inequality_is_its_definition():
    z = np.array([1.0, -2.0, 3.0])
    y = np.array([1.5, -1.0, 2.0])
    expected = np.sqrt(np.mean((z - y) ** 2)) / (np.sqrt(np.mean(z ** 2)) + np.sqrt(np.mean(y ** 2)))
    assert theil_inequality(z, y) == pytest.approx(expected, rel=1e-12)
    assert theil_inequality(z, z) == 0.0 and theil_inequality(z, -z) == pytest.approx(1.0)


@pytest.mark.usefixtures("no_pixels")
def test_models_of_the_same_aircraft_predict_a_new_manoeuvre(fitted):
    _, held, oem, ls = fitted
    res = validate({"oem": oem, "ls": ls}, [held])
    assert set(res.table["method"]) == {"oem", "ls"}
    assert set(res.table["output"]) == {"beta", "p", "r", "phi", "ay", "pdot", "rdot"}
    # 2 % noise of each signal's peak: what is left is the noise, U a few hundredths
    assert res.table["theil_u"].max() < 0.06
    assert res.table["R2"].min() > 0.985
    assert res.warnings == []
    # biases refit only where asked: the accelerations by default, none of the motion
    assert (res.table.loc[res.table["output"].isin(["beta", "p", "r", "phi"]), "bias"] == 0).all()


@pytest.mark.usefixtures("no_pixels")
def test_a_wrong_model_validates_worse(fitted):
    _, held, oem, _ = fitted
    wrong = Estimate.from_dict(oem.to_dict())
    for p in ("Cl_p", "Cn_r", "Cn_beta"):
        wrong.parameters[p]["value"] *= 0.8
    score = validate({"oem": oem, "wrong": wrong}, [held]).method_score()
    assert score["wrong"] > 3 * score["oem"]
    assert score["wrong"] > 0.1


@pytest.mark.usefixtures("no_pixels")
def test_validation_on_the_fitted_record_is_flagged(fitted):
    fit, _, oem, _ = fitted
    res = validate([oem], [fit])
    assert any("not independent" in w for w in res.warnings)
    # flown from the measured initial state, not the fitted one: still a good model
    assert res.table["theil_u"].max() < 0.06


@pytest.mark.usefixtures("no_pixels")
def test_one_line_errors(fitted):
    _, held, oem, _ = fitted
    partial = Estimate("ls", {"Cl_p": {"value": -0.5, "std": None}})
    with pytest.raises(FlightIDError, match="lacks the lateral derivative") as exc:
        validate([partial], [held])
    assert "\n" not in str(exc.value)
    still = held.copy()
    still.data["da"] = 0.0
    still.data["dr"] = 0.0
    with pytest.raises(FlightIDError, match="does not excite the lateral"):
        validate([oem], [still])
    blind = FlightRecord(held.data.drop(columns=["beta"]), held.meta, "blind")
    with pytest.raises(FlightIDError, match="beta"):
        validate([oem], [blind])
    with pytest.raises(FlightIDError, match="biases must be"):
        validate([oem], [held], biases="some")


@pytest.mark.usefixtures("no_pixels")
def test_cli_validate_writes_the_table_and_figures(fitted, tmp_path, cli):
    _, held, oem, ls = fitted
    oem.write(tmp_path / "oem.json")
    ls.write(tmp_path / "ls.json")
    sim.write_record(held, tmp_path / "held")
    out = tmp_path / "val"
    r = cli("validate", tmp_path / "oem.json", tmp_path / "ls.json", tmp_path / "held.csv", "-o", out)
    assert r.returncode == 0, r.stderr
    table = pd.read_csv(out / "validation.csv")
    assert len(table) == 14 and table["theil_u"].max() < 0.06
    assert (out / "validation_summary.csv").exists() and (out / "validation_held.png").exists()
    md = (out / "validation.md").read_text()
    assert "## Validation" in md and "oem U" in md and "ls R²" in md
    again = cli("validate", tmp_path / "oem.json", tmp_path / "held.csv", "-o", out)
    assert again.returncode == 2 and "exists; use --force" in again.stderr


@pytest.mark.usefixtures("no_pixels")
@pytest.mark.parametrize("case", ["partial", "no_record", "no_estimate"])
def test_cli_validate_errors_are_one_line(fitted, tmp_path, cli, case):
    _, held, oem, _ = fitted
    sim.write_record(held, tmp_path / "held")
    (tmp_path / "partial.json").write_text(json.dumps({"method": "ls", "parameters": {"Cl_p": -0.5}}))
    oem.write(tmp_path / "oem.json")
    args = {"partial": ["partial.json", "held.csv"], "no_record": ["oem.json"], "no_estimate": ["held.csv"]}[case]
    r = cli("validate", *[tmp_path / a for a in args], "-o", tmp_path / "v")
    message = {"partial": "lacks the lateral derivative", "no_record": "no record given",
               "no_estimate": "no estimate given"}[case]
    assert r.returncode == 2 and message in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr


def _run_data(tmp_path, **validation):
    return {"output": str(tmp_path / "out"), "truth": True,
            "records": [{"model": "lateral", "case": 5, "noise_pct": 2.0, "seed": 1},
                        {"model": "lateral", "case": 4, "noise_pct": 2.0, "seed": 2}],
            "methods": [{"method": "ls"}, {"method": "oem"}], "validation": validation}


@pytest.mark.usefixtures("no_pixels")
@pytest.mark.slow
def test_run_holds_back_the_validation_records_and_reports(tmp_path):
    cfg = Config.from_dict(_run_data(tmp_path, records=["case4"]), base_dir=tmp_path)
    res = run(cfg, progress=False)
    assert all(e.record == "case5" for e in res.estimates)  # case4 held back
    table = pd.read_csv(tmp_path / "out" / "validation.csv")
    assert set(table["record"]) == {"case4"} and set(table["method"]) == {"ls", "oem"}
    # the paper's 3-DOF model and the output-error model are the same physics
    assert table["theil_u"].max() < 0.1
    md = (tmp_path / "out" / "report.md").read_text()
    assert "## Validation" in md and "## Method disagreement" in md
    assert md.index("## Validation") < md.index("## Method disagreement")


@pytest.mark.parametrize("validation, message", [
    ({"records": ["case9"]}, "no record named 'case9'"),
    ({"records": ["case4", "case5"]}, "every record to estimate from is held back"),
    ({"records": "case4"}, "must be a list of record names"),
    ({"records": ["case4"], "biases": "some"}, "biases must be one of"),
    ({"records": ["case4"], "seed": 1}, "unknown key 'seed'"),
])
@pytest.mark.usefixtures("no_pixels")
def test_validation_config_errors(tmp_path, validation, message):
    with pytest.raises(FlightIDError, match=message) as exc:
        Config.from_dict(_run_data(tmp_path, **validation), base_dir=tmp_path)
    assert "\n" not in str(exc.value)


@pytest.mark.usefixtures("no_pixels")
def test_a_campaign_refuses_validation(tmp_path):
    from flightid.campaign import Campaign

    with pytest.raises(FlightIDError, match=r"\[validation\] is for flightid run") as exc:
        Campaign.from_dict(_run_data(tmp_path, records=["case4"]), base_dir=tmp_path)
    assert "\n" not in str(exc.value)


@pytest.mark.usefixtures("no_pixels")
def test_disagreement_section_names_pairs_and_causes(fitted, tmp_path):
    from flightid.report import compare

    fit, held, oem, ls = fitted
    off = Estimate.from_dict(ls.to_dict())
    off.method = "ls"
    off.parameters["Cn_r"]["value"] += 10 * (ls.std("Cn_r") + oem.std("Cn_r"))
    res = validate({"oem": oem, "off": off}, [held])
    rep = compare({"oem": oem, "off": off}, records=[fit], output_dir=tmp_path / "r", figures=False,
                  validation=res)
    md = rep.markdown.read_text()
    section = md[md.index("## Method disagreement"):]
    row = next(line for line in section.splitlines() if line.startswith("| Cn_r"))
    assert "oem better" in row  # the shifted Cn_r predicts the held-back manoeuvre worse
    assert "residuals close to white" in section or "coloured residuals" in section
    assert "variance inflation" in section
    assert (tmp_path / "r" / "validation.csv").exists()


@pytest.mark.usefixtures("no_pixels")
@needs_attas
def test_attas_aileron_model_validated_on_the_rudder_part(tmp_path):
    """tools/configs/attas_disagreement.toml: every method fitted on the aileron part, flown on
    the rudder part; the flow angle and attitudes lead the inertial channels (negative delays)."""
    from flightid.runs import read_config

    res = run(read_config(REPO / "tools" / "configs" / "attas_disagreement.toml"), output=tmp_path / "o",
              progress=False)
    assert all(e.record == "ailrud1_1" for e in res.estimates)
    assert -0.03 < res.reconstruction.delay["beta"] < -0.01
    table = pd.read_csv(tmp_path / "o" / "validation.csv")
    score = table.groupby("method")["theil_u"].mean()
    assert set(score.index) == {"ls", "oem", "delta-refined", "delta-paper"}
    # the refined Delta method's model predicts the held-back rudder manoeuvre best
    assert score.idxmin() == "delta-refined" and score["delta-refined"] < 0.2
    md = (tmp_path / "o" / "report.md").read_text()
    assert "## Validation" in md and "## Method disagreement" in md and "Cy_dr" in md


@pytest.mark.usefixtures("no_pixels")
def test_an_estimate_without_offsets_is_validated_with_them_refit():
    """fdee does not estimate C_0: validation refits them on the record (as it refits the
    output biases) and its model predicts a held-back manoeuvre as well as ls's."""
    from flightid.estimators import make_estimator
    from flightid.manoeuvres import preset
    from flightid.simulation.lateral import simulate_lateral

    fit = simulate_lateral(preset("msine_ar"), noise_pct=2.0, seed=1)
    held = simulate_lateral(preset("case5"), noise_pct=2.0, seed=2)
    fdee, ls = make_estimator("fdee").fit(fit), make_estimator("ls").fit(fit)
    assert "Cy_0" not in fdee.parameters
    u = validate({"fdee": fdee, "ls": ls}, [held]).table.groupby("method")["theil_u"].mean()
    assert u["fdee"] < 0.06 and u["fdee"] < 1.2 * u["ls"]  # measured 0.035 and 0.035


def _truth_estimate() -> Estimate:
    return Estimate("truth", {k: {"value": v, "std": None} for k, v in sim.default_derivatives().items()})


@pytest.mark.usefixtures("no_pixels")
def test_segments_fly_the_truth_at_the_noise_level_in_every_segment():
    """The simulator's own derivatives flown in segments, each from the measured state at its
    start: each segment's Theil U is that of the noise alone (the clean record against the noisy),
    up to twice it: a segment starts from a measured, noisy state, whose error it carries."""
    inputs = lambda t: (HELD_AILERON(t), HELD_RUDDER(t))  # noqa: E731
    clean = sim.independent_record(sim.default_aircraft(), sim.default_derivatives(), inputs, duration=15.0,
                                   accel_position=ACCEL_POSITION, moment_reference=MOMENT_REFERENCE,
                                   pitch_rate_amplitude=0.01, name="held")
    held = add_noise(clean, 2.0, 2)
    res = validate([_truth_estimate()], [held], segments=[0, 5, 10])
    seg = res.segment_table
    assert sorted(set(seg["segment"])) == [1, 2, 3] and list(seg["start"].unique()) == pytest.approx([0, 5, 10], abs=0.03)
    assert seg.groupby("output")["n"].sum().eq(len(held)).all()
    for r in seg.itertuples():
        part = (held.t >= r.start - 1e-9) & (held.t <= r.end + 1e-9)
        noise_u = theil_inequality(held[r.output][part], clean[r.output][part])
        assert r.theil_u < 2 * noise_u + 0.005, (r.output, r.segment, r.theil_u, noise_u)
    # seconds per segment, as oem cuts: three pieces of 5 s
    assert validate([_truth_estimate()], [held], segments=5.0).segment_table["segment"].max() == 3


@pytest.mark.usefixtures("no_pixels")
def test_one_segment_is_the_flight_flown_whole(fitted):
    _, held, oem, _ = fitted
    whole = validate([oem], [held])
    assert whole.segment_table.empty
    for segments in (100.0, [0.0]):
        one = validate([oem], [held], segments=segments)
        pd.testing.assert_frame_equal(one.table, whole.table)
        assert (one.segment_table["segment"] == 1).all()
        merged = one.segment_table.set_index("output")["theil_u"]
        assert merged.to_numpy() == pytest.approx(whole.table.set_index("output").loc[merged.index, "theil_u"])


@pytest.mark.usefixtures("no_pixels")
@pytest.mark.parametrize("segments, message", [
    ("0,20", "segment start 20 s is outside record held"), ("-1,5", "segment start -1 s is outside"),
    ("0,8,4", "the starts must increase"), ("0,a", "--segments must be seconds or comma-separated"),
    ("0", "segments must be a positive number")])
def test_cli_validate_segment_errors_are_one_line(fitted, tmp_path, capsys, segments, message):
    from flightid.cli import main
    _, held, oem, _ = fitted
    sim.write_record(held, tmp_path / "held")
    oem.write(tmp_path / "oem.json")
    code = main(["validate", tmp_path / "oem.json", tmp_path / "held.csv", f"--segments={segments}", "-o", tmp_path / "v"])
    err = capsys.readouterr().err
    assert code == 2 and message in err, err
    assert len(err.strip().splitlines()) == 1 and not (tmp_path / "v").exists()


@pytest.mark.usefixtures("no_pixels")
def test_cli_validate_writes_the_segment_table(fitted, tmp_path, capsys):
    from flightid.cli import main
    _, held, oem, _ = fitted
    sim.write_record(held, tmp_path / "held")
    oem.write(tmp_path / "oem.json")
    assert main(["validate", tmp_path / "oem.json", tmp_path / "held.csv", "--segments", "0,7.5",
                 "-o", tmp_path / "v"]) == 0
    seg = pd.read_csv(tmp_path / "v" / "validation_segments.csv")
    assert len(seg) == 14 and set(seg["segment"]) == {1, 2} and seg["theil_u"].max() < 0.06
    assert "segment (s)" in (tmp_path / "v" / "validation.md").read_text()
    assert "validation_segments.csv" in capsys.readouterr().out
