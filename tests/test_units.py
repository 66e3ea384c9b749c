"""``ppftool.units``: lengths with unit suffixes, and decibels against their closed forms."""

import numpy as np
import pytest

from ppftool.errors import ParameterError
from ppftool.units import LENGTH_UNITS_M, UNITS, db, parse_length, parse_number, parse_quantity


@pytest.mark.parametrize(
    "text, metres",
    [
        ("37in", 37 * 0.0254),  # the thesis beam's span, exactly 0.9398 m
        ("940mm", 0.94),
        ("94 cm", 0.94),
        ("0.94m", 0.94),
        ("0.94", 0.94),  # a bare number is metres
        ("3ft", 3 * 0.3048),
        ("0.125in", 0.003175),  # the beam thickness
        (" 2.54E1 MM ", 0.0254),  # exponent, spaces and upper-case unit
        ("-1mm", -0.001),  # the sign is kept: validating it is the caller's business
        (".5in", 0.0127),
    ],
)
def test_lengths_with_suffixes_are_metres(text, metres):
    assert parse_length(text, "length") == pytest.approx(metres, rel=1e-15)


def test_numbers_pass_through_as_metres():
    assert parse_length(0.5, "width") == 0.5
    assert parse_length(2, "width") == 2.0
    assert isinstance(parse_length(2, "width"), float)


def test_the_unit_table_holds_the_international_inch_and_foot():
    assert LENGTH_UNITS_M["in"] == 0.0254  # exact by definition (1959)
    assert LENGTH_UNITS_M["ft"] == pytest.approx(12 * LENGTH_UNITS_M["in"], rel=1e-15)


@pytest.mark.parametrize(
    "value, message",
    [
        ("3furlongs", "unknown unit 'furlongs'"),
        ("in", "expected a length"),
        ("1.2.3mm", "expected a length"),
        ("", "expected a length"),
        (True, "expected a length"),
        (None, "expected a length"),
    ],
)
def test_bad_lengths_name_the_parameter(value, message):
    with pytest.raises(ParameterError, match=f"^patch_length: {message}") as info:
        parse_length(value, "patch_length")
    assert info.value.parameter == "patch_length"


def test_numbers_are_read_from_text_and_non_finite_ones_only_when_asked():
    assert parse_number("2500", "fs") == 2500.0
    assert parse_number(" -1.5e-3 ", "delay") == -1.5e-3
    assert parse_number(7, "fs") == 7.0
    assert parse_number("inf", "t_on", finite=False) == float("inf")
    for value, finite in (("inf", True), ("nan", False), ("2.5 Hz", True), (None, True)):
        with pytest.raises(ParameterError, match="^fs: expected a") as info:
            parse_number(value, "fs", finite=finite)
        assert info.value.parameter == "fs"


def test_db_is_twenty_log10_of_the_magnitude():
    # closed forms: |10^k| is 20 k dB; |1 + j| is sqrt(2), 10 log10(2) dB; the sign is ignored
    assert db(np.array([1e-3, 1.0, 1e4])) == pytest.approx([-60.0, 0.0, 80.0], abs=1e-12)
    assert float(db(1 + 1j)) == pytest.approx(10 * np.log10(2.0), rel=1e-15)
    assert float(db(-0.5)) == pytest.approx(-20 * np.log10(2.0), rel=1e-15)
    assert float(db(0.5 + 0j)) == float(db(-0.5j))


def test_db_of_a_ratio_is_the_difference_of_the_dbs():
    rng = np.random.default_rng(12)
    a = rng.normal(size=50) + 1j * rng.normal(size=50)
    b = rng.normal(size=50) + 1j * rng.normal(size=50)
    np.testing.assert_allclose(db(a / b), db(a) - db(b), atol=1e-12)


@pytest.mark.parametrize(
    "text, quantity, si",
    [
        ("200GPa", "pressure", 200e9),
        ("70000 MPa", "pressure", 70e9),
        ("101.325kPa", "pressure", 101325.0),
        ("70e9", "pressure", 70e9),  # a bare number is in SI units
        ("7.85g/cm^3", "density", 7850.0),
        ("7.85 g/cm3", "density", 7850.0),  # the caret may be left out
        ("2700KG/M^3", "density", 2700.0),
        ("2.5kHz", "frequency", 2500.0),
        ("33.2 Hz", "frequency", 33.2),
        ("1mV", "voltage", 1e-3),
        ("10V", "voltage", 10.0),
        ("500ms", "time", 0.5),
        ("-2s", "time", -2.0),  # the sign is kept, as for lengths
        ("37in", "length", 37 * 0.0254),
    ],
)
def test_quantities_with_suffixes_are_si(text, quantity, si):
    assert parse_quantity(text, "x", quantity) == pytest.approx(si, rel=1e-15)


def test_a_suffixed_value_is_the_bare_value_it_stands_for():
    # the factors are exact decimal powers: 2.5kHz is 2500 to the last bit, as typed
    assert parse_quantity("2.5kHz", "fs", "frequency") == 2500.0
    assert parse_quantity("0.19mm", "t", "length") == 0.00019
    assert parse_quantity("66GPa", "e", "pressure") == parse_quantity("66e9", "e", "pressure")


@pytest.mark.parametrize(
    "value, quantity, message",
    [
        ("200Hz", "pressure", "'Hz' is a unit of frequency, not of pressure (takes Pa, kPa,"),
        ("1mm", "voltage", "'mm' is a unit of length, not of voltage (takes V, mV)"),
        ("3parsec", "time", "unknown unit 'parsec' in '3parsec' (a time takes s, ms)"),
        ("fast", "frequency", "expected a frequency such as 2500, 2500Hz or 2.5kHz"),
        (True, "voltage", "expected a voltage"),
        ("inf", "time", "expected a finite time"),
        ("nan Hz", "frequency", "expected a frequency"),
    ],
)
def test_bad_quantities_name_the_parameter_and_the_units_it_takes(value, quantity, message):
    with pytest.raises(ParameterError) as info:
        parse_quantity(value, "fs", quantity)
    assert info.value.parameter == "fs" and message in info.value.message


def test_infinite_quantities_only_when_asked():
    assert parse_quantity("inf", "t_on", "time", finite=False) == float("inf")
    assert parse_quantity("-inf s", "t_on", "time", finite=False) == float("-inf")


def test_no_two_units_differ_only_by_case():
    # units are matched in any case: MPa and mPa, or MV and mV, would be ambiguous
    spelled = [u.lower() for table in UNITS.values() for u in table]
    assert len(spelled) == len(set(spelled))
