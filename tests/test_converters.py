"""The board's converter constants against PPF_T8.C's own formulas (thesis appendix B)."""

import pytest

from ppftool.numerics.converters import ADC_GAIN, ADC_RANGE_V, adc_step


def test_adc_step_is_the_reciprocal_of_ppf_t8s_ad_scale():
    ad_scale = 4096 / (20 / 3.005)  # codes per sensor volt, as PPF_T8.C defines AD_SCALE
    assert adc_step(12) == pytest.approx(1 / ad_scale, rel=1e-15)
    assert ADC_GAIN == 3.005 and ADC_RANGE_V == 10.0


def test_adc_step_scales_with_bits_range_and_gain_and_is_zero_when_ideal():
    assert adc_step(0) == 0.0
    assert adc_step(16) == pytest.approx(adc_step(12) / 16)
    assert adc_step(12, range_v=5.0, gain=1.0) == pytest.approx(10.0 / 4096)
