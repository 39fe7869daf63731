"""One reader of the estimators' options: every constructor option of every registered method
and of the reconstruction is documented, is a flag of ``flightid estimate`` / ``flightid
reconstruct`` and a key of the run file, and the flag and the key give the same checked
specification. An option added in one place only (constructor, docstring, command line) fails here."""

from __future__ import annotations

import pytest

from flightid.cli import build_parser, parse_args
from flightid.errors import FlightIDError
from flightid.estimators import REGISTRY, estimator_class
from flightid.reconstruction import FlightPathReconstruction
from flightid.runs.config import Config, read_method, read_reconstruction
from flightid.runs.options import _entries, descriptions, given_options, options_of, parse_value, to_text

CLASSES = {m: estimator_class(m) for m in REGISTRY} | {"reconstruction": FlightPathReconstruction}
RECORD = {"model": "lateral", "case": 5}


def _generated(command: str) -> set[str]:
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command").choices[command]
    return set(sub.get_default("option_names"))


@pytest.mark.parametrize("name", list(CLASSES))
def test_every_option_documented_and_nothing_else(name):
    cls = CLASSES[name]
    options = {o.name: o for o in options_of(cls)}
    undocumented = sorted(n for n, o in options.items() if not o.description)
    assert not undocumented, f"{cls.__name__}: options without a docstring entry: {undocumented}"
    # the docstrings of the classes whose constructors declare options; a mixin's (the stall's
    # TwoStageStall) describes options of the estimators built on it that take them (oem, not fem)
    declaring = [k for k in cls.__mro__ if "__init__" in k.__dict__ and k.__module__.startswith("flightid")]
    stray = sorted({n for k in declaring for n in _entries(k.__dict__.get("__doc__") or "")} - set(options))
    assert not stray, f"{cls.__name__}: docstring entries that are no option: {stray}"


def test_every_entry_of_a_mixin_is_an_option_of_an_estimator_built_on_it():
    mixins = {k for cls in CLASSES.values() for k in cls.__mro__[1:]
              if "__init__" not in k.__dict__ and k.__module__.startswith("flightid") and k.__doc__}
    for mixin in mixins:
        taken = {o.name for cls in CLASSES.values() if issubclass(cls, mixin) for o in options_of(cls)}
        stray = sorted(set(descriptions(mixin)) - taken)
        assert not stray, f"{mixin.__name__}: docstring entries no estimator built on it takes: {stray}"


def test_every_option_is_a_flag_and_every_flag_an_option():
    methods = {o.name for m in REGISTRY for o in options_of(CLASSES[m])}
    assert _generated("estimate") == methods
    assert _generated("reconstruct") == {o.name for o in options_of(FlightPathReconstruction)}
    assert "min_delay" in _generated("reconstruct")


def _cases():
    for method, cls in CLASSES.items():
        for o in options_of(cls):
            if o.default is not None:  # None is "not given"; a run file has no null either
                yield pytest.param(method, o, id=f"{method}-{o.name}")


@pytest.mark.parametrize("method,option", list(_cases()))
def test_flag_and_run_file_key_give_one_spec(method, option):
    """Each option at its default, once as a flag and once as a run-file key: the same
    checked options (a flag that reads its value back wrong, or a key the reader drops, fails)."""
    plain = list(option.default) if option.listed else option.default  # TOML has lists, not tuples
    if option.switch:
        flag = [option.flag] if option.default else ["--no-" + option.flag[2:]]
    else:
        flag = [option.flag, to_text(option.default)]
    if method == "reconstruction":
        args = parse_args(["reconstruct", "r.csv", *flag, "-o", "out"])
        from_cli = read_reconstruction(given_options(args, args.option_names))
        from_file = Config.from_dict({"records": [RECORD], "methods": ["ls"],
                                      "reconstruction": {option.name: plain}}).reconstruction
    else:
        args = parse_args(["estimate", "r.csv", "--method", method, *flag, "-o", "e.json"])
        from_cli = read_method({"method": method, **given_options(args, args.option_names)}).options
        from_file = Config.from_dict({"records": [RECORD],
                                      "methods": [{"method": method, option.name: plain}]}).methods[0].options
    assert from_cli == from_file == {option.name: plain}


def test_values_as_in_a_run_file():
    assert [parse_value(t) for t in ("3", "-0.2", "1e-6", "true", "paper", "ax,p", "0.1,2")] == \
        [3, -0.2, 1e-6, True, "paper", ["ax", "p"], [0.1, 2]]
    args = parse_args(["reconstruct", "r.csv", "-o", "c", "--min-delay", "-0.2", "--fix", "bias_p=0.001",
                       "--fix", "delay_beta=0.1", "--biases", "ax", "--scales", "none", "--no-estimate-delays"])
    assert read_reconstruction(given_options(args, args.option_names)) == {
        "min_delay": -0.2, "fix": {"bias_p": 0.001, "delay_beta": 0.1}, "biases": ["ax"], "scales": [],
        "estimate_delays": False}
    args = parse_args(["estimate", "r.csv", "--method", "oem", "--biases", "ay,pdot", "--fix", "Cl_p=-0.5",
                       "-o", "e.json"])
    assert given_options(args, args.option_names) == {"biases": ["ay", "pdot"], "fix": {"Cl_p": -0.5}}
    with pytest.raises(FlightIDError, match="--fix Cl_p=... given twice"):
        given_options(parse_args(["estimate", "r.csv", "--method", "oem", "--fix", "Cl_p=1", "--fix", "Cl_p=2",
                                  "-o", "e"]), ["fix"])
    with pytest.raises(FlightIDError, match="--max-iterations given 2 times"):
        given_options(parse_args(["estimate", "r.csv", "--method", "oem", "--max-iterations", "3",
                                  "--max-iterations", "4", "-o", "e"]), ["max_iterations"])


def test_one_check_names_the_option():
    """A bad value is refused by the one reader, before any record is read, for the flag and the key alike."""
    with pytest.raises(FlightIDError, match="^max_iterations must be an integer >= 1; got 0$"):
        read_method({"method": "oem", "max_iterations": 0})
    with pytest.raises(FlightIDError, match=r"\[\[methods\]\] #1: .*max_iterations"):
        Config.from_dict({"records": [RECORD], "methods": [{"method": "oem", "max_iterations": 0}]})
    with pytest.raises(FlightIDError, match=r"\[reconstruction\]: .*unknown name\(s\) pp"):
        Config.from_dict({"records": [RECORD], "methods": ["ls"], "reconstruction": {"biases": ["pp"]}})
    with pytest.raises(FlightIDError, match="write the options inline"):
        Config.from_dict({"records": [RECORD], "methods": [{"method": "ls", "options": {"axis": "lateral"}}]})


@pytest.mark.parametrize("method,option,text,value", [
    ("oem", "outputs", "q", ["q"]), ("fem", "outputs", "q,theta", ["q", "theta"]),
    ("delta-oe", "outputs", "q", ["q"]), ("ls", "regressors", "beta", ["beta"]),
    ("fdee", "frequencies", "0.5,1", [0.5, 1])])
def test_one_value_of_a_list_option_is_a_list(method, option, text, value):
    """A list option whose default is None (annotated as a list) given one value is a list of
    one, on the command line and in the run file, as a list option with a list default is."""
    flag = "--" + option.replace("_", "-")
    args = parse_args(["estimate", "r.csv", "--method", method, flag, text, "-o", "e.json"])
    from_cli = read_method({"method": method, **given_options(args, args.option_names)}).options
    from_file = Config.from_dict({"records": [RECORD], "methods": [
        {"method": method, option: parse_value(text)}]}).methods[0].options
    assert from_cli == from_file == {option: value}
