"""The thesis board's converters: the constants the ADC and DAC scale with.

PPF_T8.C reads the sensor through a 12-bit +-10 V ADC behind a board amplifier of gain
``ADCGAIN = 3.005`` (``AD_SCALE = 4096 / (20 / ADCGAIN)``) and writes the control through a
12-bit +-10 V DAC (``UTOINT16(x) = x * 204.7 + 2047``). The model stage records the board gain
(``BeamParameters.adc_gain``, default :data:`ADC_GAIN`); the FRF test and the run read it from
there.
"""

#: The A/D board amplifier's gain in front of the converter (PPF_T8.C ``ADCGAIN``).
ADC_GAIN = 3.005
#: The ADC's input range, +-V at the converter.
ADC_RANGE_V = 10.0
#: The DAC's output range, +-V.
DAC_RANGE_V = 10.0


def adc_step(bits: int, range_v: float = ADC_RANGE_V, gain: float = ADC_GAIN) -> float:
    """Sensor volts per ADC code: ``2 range_v / 2**bits / gain`` (0 for an ideal ADC, 0 bits).

    Examples
    --------
    >>> round(adc_step(12) * 1e3, 3)  # the thesis board: mV per code
    1.625
    """
    if bits == 0:
        return 0.0
    return 2 * range_v / 2**bits / gain
