"""A run file's [structure]: the model structure selected on the run's records, written with
the run, and estimated by the methods that take a model file."""

import json

import pytest

from flightid.cli import main
from flightid.errors import FlightIDError
from flightid.models.model_file import read_model
from flightid.records import Estimate
from flightid.runs.config import Config

#: 3-DOF case 5 with a known cubic yawing-moment term Cn += -40 beta^3, 1 % noise (as
#: tests/test_stepwise.py's cubic_record)
RECORD = '''
[[records]]
name = "cubic"
model = "lateral"
case = 5
noise_pct = 1
seed = 4
nonlinear = {Cn_beta3 = -40.0}
'''


def _write(tmp_path, structure: str, name="run.toml"):
    """A run file of the record, ``methods = ["ls"]`` and the ``[structure]`` lines given."""
    path = tmp_path / name
    path.write_text(f'output = "out"\nmethods = ["ls"]\n{RECORD}\n[structure]\n{structure}')
    return path


def test_structure_is_selected_written_and_estimated_by_ls(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    path = _write(tmp_path, 'method = "stepwise"\naxis = "lateral"\n'
                            'terms = ["beta*abs(beta)"]\n')
    assert main(["run", str(path)]) == 0
    out = tmp_path / "out"
    model = read_model(out / "model.toml")
    assert model.terms["Cn"] == ("beta", "p", "r", "da", "dr", "beta**3") and (out / "structure.md").exists()
    info = json.loads((out / "run.json").read_text())
    assert info["config"]["structure"]["options"] == {"axis": "lateral", "terms": ["beta*abs(beta)"]}
    assert info["config"]["methods"][0]["options"]["model"] == str((out / "model.toml").resolve())
    est = Estimate.read(out / "estimates" / "ls.json")
    assert abs(est.value("Cn_beta**3") + 40.0) < 3 * est.std("Cn_beta**3")
    assert "structure (stepwise, lateral)" in capsys.readouterr().out
    for f in out.rglob("*"):  # every output but the model file gone: it alone is refused before any work
        if f.is_file() and f.name != "model.toml":
            f.unlink()
    assert main(["run", str(path)]) != 0
    assert "model.toml exists; use --force" in capsys.readouterr().err and not (out / "run.json").exists()


def test_unknown_key_in_structure_is_a_one_line_error_before_any_work(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    path = _write(tmp_path, 'f_inn = 4\n')
    assert main(["run", str(path)]) != 0
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "[structure]: unknown key 'f_inn'" in err and "f_in" in err and "use" in err
    assert not (tmp_path / "out").exists()
    mof = _write(tmp_path, 'method = "mof"\nf_in = 4\n', "mof.toml")
    assert main(["run", str(mof)]) != 0
    assert "unknown key 'f_in'" in capsys.readouterr().err  # a stepwise option is not mof's


def test_two_models_and_bad_values_are_errors(tmp_path):
    (tmp_path / "m.toml").write_text('axis = "lateral"\n[terms]\nCn = ["beta", "p", "r", "da", "dr"]\n')
    data = {"records": [{"model": "lateral", "case": 5}], "structure": {}}
    with pytest.raises(FlightIDError, match="method 'ls' names its own model .*two models"):
        Config.from_dict(dict(data, methods=[{"method": "ls", "model": "m.toml"}]), base_dir=tmp_path)
    own = Config.from_dict(dict(data, methods=[{"method": "ls", "model": "m.toml"}], structure={"use": False}),
                           base_dir=tmp_path)
    assert own.structure == {"method": "stepwise", "options": {}, "use": False}
    with pytest.raises(FlightIDError, match="no method takes a model file"):
        Config.from_dict(dict(data, methods=["delta-paper"]), base_dir=tmp_path)
    with pytest.raises(FlightIDError, match=r"\[structure\]: .*structure method must be one of"):
        Config.from_dict(dict(data, methods=["ls"], structure={"method": "swr"}), base_dir=tmp_path)
    with pytest.raises(FlightIDError, match=r"\[structure\].*pse_variance"):
        Config.from_dict(dict(data, methods=["ls"], structure={"pse_variance": "mean"}), base_dir=tmp_path)
    terms = Config.from_dict(dict(data, methods=["ls"], structure={"terms": "beta**3"}), base_dir=tmp_path)
    assert terms.structure["options"]["terms"] == ["beta**3"]  # one expression: a list of one, as on the CLI


def test_a_campaign_refuses_structure(tmp_path):
    from flightid.campaign import Campaign

    data = {"records": [{"model": "lateral", "case": 5}], "methods": ["ls"], "structure": {"axis": "lateral"}}
    with pytest.raises(FlightIDError, match=r"\[structure\] is for flightid run") as exc:
        Campaign.from_dict(data, base_dir=tmp_path)
    assert "\n" not in str(exc.value)


@pytest.mark.slow
def test_oem_estimates_the_chosen_structure(tmp_path, monkeypatch):
    """The anchors' use: the structure found by equation error, estimated by output error."""
    monkeypatch.chdir(tmp_path)
    path = _write(tmp_path, 'axis = "lateral"\n')
    path.write_text(path.read_text().replace('methods = ["ls"]', 'methods = ["oem"]'))
    assert main(["run", str(path)]) == 0
    est = Estimate.read(tmp_path / "out" / "estimates" / "oem.json")
    assert abs(est.value("Cn_beta**3") + 40.0) < 3 * est.std("Cn_beta**3")
