"""A hypothesis fuzz of the option parsers (#15): whatever text an option or a ``--config`` key is
given, the outcome is the value or one ``Error:`` line naming the option, exit 2; never an
internal error or a traceback.

The command lines read a missing input file, so that a value the options take ends at once in
that file's error (exit 1) instead of running a stage; the fuzz stays cheap (a few seconds)."""

import json
import math
import os

import hypothesis
import typer
from helpers import run_cli
from typer import _click

from ppftool.cli import app
from ppftool.cli.options import number_or_word, numbers, quantity_or_word, word
from ppftool.errors import ParameterError
from ppftool.units import UNITS, parse_number, parse_quantity

st = hypothesis.strategies

FUZZ = hypothesis.settings(max_examples=150, deadline=None, derandomize=True)
"""Deterministic (the same examples every run), no per-example deadline on a loaded machine."""

CLI_FUZZ = hypothesis.settings(FUZZ, max_examples=60)
"""Fewer examples for a whole command line (tens of milliseconds each)."""

MISSING = "nothere.h5"


def _commands(command, path=()):
    """(command path, click command) of every leaf command."""
    for name, sub in getattr(command, "commands", {}).items():
        if getattr(sub, "commands", None):
            yield from _commands(sub, (*path, name))
        else:
            yield (*path, name), sub


def _value_options():
    """(command path, flag) of every option taking a value, but the files it writes and reads
    (their errors are test_cli_files.py's)."""
    files = {"--output", "--config", "--into", "--emit-c", "--emit-mat"}
    pairs = []
    for path, command in _commands(typer.main.get_command(app)):
        for param in command.get_params(_click.Context(command)):
            if param.param_type_name != "option" or param.is_flag:
                continue
            flag = next(o for o in param.opts if o.startswith("--"))
            if flag not in files and flag != "--help":
                pairs.append((path, flag))
    return pairs


OPTIONS = _value_options()

# Text a user or a script might type: numbers in every spelling, units, lists, words, junk.
NUMBER_TEXT = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(min_value=-(10**30), max_value=10**30).map(str),
    st.from_regex(r"\A[-+]?\d{0,4}(\.\d{0,3})?([eE][-+]?\d{1,4})?\Z", fullmatch=True),
)
UNIT_TEXT = st.builds(
    lambda number, unit, space: f"{number}{space}{unit}",
    NUMBER_TEXT,
    st.sampled_from([u for table in UNITS.values() for u in table] + ["parsec", "K", "%", ""]),
    st.sampled_from(["", " "]),
)
TEXT = st.one_of(
    NUMBER_TEXT,
    UNIT_TEXT,
    st.lists(NUMBER_TEXT, min_size=0, max_size=4).map(",".join),
    st.text(st.characters(blacklist_categories=("Cs",)), max_size=12),  # no lone surrogates
    st.sampled_from(
        ["", " ", "-", "--", "nan", "inf", "-inf", "true", "none", "never", ":", "x:y"]
    ),
)


def _assert_one_error_line(result, flag: str | None = None) -> str:
    err = result.stderr.decode()
    assert err.startswith("Error: ") and err.count("\n") == 1, err
    assert "internal error" not in err and "Traceback" not in err, err
    if flag is not None and result.returncode == 2:
        assert "--" in err, err  # a value refused names an option (``Error: --fs: ...``)
    return err


TAILS = {
    ("show",): [],
    ("plot",): ["-o", "out.png"],
    ("export",): ["--what", "frf", "-o", "out.csv"],
}
"""What a command line needs beyond the fuzzed option (``-o out.h5`` by default)."""


def _command_line(path, flag, value) -> list[str]:
    """``path`` with ``flag value`` on an input that does not exist (``model``: options that
    no model takes, so that nothing is built)."""
    if path == ("model",):
        other = ["--length", "-1"] if flag == "--modes" else ["--modes", "0"]
        return ["model", flag, value, *other, "-o", "out.h5"]
    missing = "nothere.csv" if path[0] == "import" else MISSING
    tail = TAILS.get(path, ["-o", "out.h5"])
    if flag == "--what":
        tail = ["-o", "out.csv"]
    return [*path, missing, flag, value, *tail]


@CLI_FUZZ
@hypothesis.given(option=st.sampled_from(OPTIONS), value=TEXT)
def test_any_text_for_an_option_is_its_value_or_one_line_naming_it(option, value, tmp_path_factory):
    path, flag = option
    folder = tmp_path_factory.getbasetemp()
    result = run_cli(*_command_line(path, flag, value), cwd=folder)
    assert result.returncode in (1, 2), result.stderr
    err = _assert_one_error_line(result, flag)
    if result.returncode == 1:  # the value was taken: what follows is the missing input
        assert "nothere." in err, err
    assert not any(os.path.exists(folder / f"out.{s}") for s in ("h5", "png", "csv"))


def _toml(value) -> str:
    """``value`` as a TOML value (a tiny writer: tomllib reads only)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return (
            repr(value)
            if math.isfinite(value)
            else {"nan": "nan", "inf": "inf"}.get(repr(value), "-inf")
        )
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)  # TOML has no surrogate-pair escapes
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return "{" + ", ".join(f"k{i} = {_toml(v)}" for i, v in enumerate(value.values())) + "}"


SCALARS = st.one_of(
    st.booleans(),
    st.integers(min_value=-(2**63), max_value=2**63 - 1),
    st.floats(allow_nan=True, allow_infinity=True),
    TEXT,
)
TOML_VALUES = st.one_of(
    SCALARS,
    st.lists(SCALARS, max_size=3),
    st.dictionaries(st.just("k"), SCALARS, max_size=1),
)
MEASURE_KEYS = [flag.lstrip("-") for path, flag in OPTIONS if path == ("measure",)]


@CLI_FUZZ
@hypothesis.given(key=st.sampled_from(MEASURE_KEYS), value=TOML_VALUES)
def test_any_config_value_is_taken_or_refused_naming_the_file_and_key(key, value, tmp_path_factory):
    folder = tmp_path_factory.getbasetemp()
    config = folder / "fuzz.toml"
    config.write_text(f"[measure]\n{key} = {_toml(value)}\n")
    result = run_cli("measure", MISSING, "--config", config, "-o", "out.h5", cwd=folder)
    assert result.returncode in (1, 2), result.stderr
    err = _assert_one_error_line(result)
    if result.returncode == 2:
        assert err.startswith(f"Error: --config: {config}: [measure] {key}: "), err
    else:
        assert MISSING in err, err


@FUZZ
@hypothesis.given(
    kind=st.sampled_from(sorted(UNITS)),
    value=st.one_of(TEXT, SCALARS, st.none()),
    finite=st.booleans(),
)
def test_parse_quantity_returns_a_number_or_a_parameter_error_repeating_the_value(
    kind, value, finite
):
    try:
        number = parse_quantity(value, "x", kind, finite=finite)
    except ParameterError as exc:
        assert exc.parameter == "x" and "\n" not in exc.message
        assert repr(value) in exc.message or str(value) in exc.message, exc.message
        return
    assert isinstance(number, float) and not math.isnan(number)
    assert math.isfinite(number) or not finite


@FUZZ
@hypothesis.given(value=st.one_of(TEXT, SCALARS))
def test_the_option_parsers_return_values_or_a_value_error(value):
    parsers = [
        numbers("frequency", "h").parser,
        numbers(None, "h").parser,
        word(("model", "identified"), "h", aliases={"truth": "model"}).parser,
        number_or_word(("none", "plant"), "h").parser,
        quantity_or_word("time", {"never": None}, "h").parser,
    ]
    for parse in parsers:
        try:
            parse(value)
        except ValueError as exc:
            assert "\n" not in str(exc) and str(exc), exc
    try:
        assert not math.isnan(parse_number(value, "x"))
    except ParameterError as exc:
        assert exc.message.startswith("expected a") and "\n" not in exc.message
