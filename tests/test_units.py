"""``ppftool.units``: lengths with unit suffixes, and decibels against their closed forms."""

import numpy as np
import pytest

from ppftool.errors import ParameterError
from ppftool.units import LENGTH_UNITS_M, db, parse_length, parse_number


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
