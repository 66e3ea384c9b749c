"""The ``--disturbance`` grammar and the signals it names, against closed forms and scipy."""

import numpy as np
import pytest
from scipy.signal import welch

from ppftool.errors import DataError, ParameterError
from ppftool.run_disturbances import (
    DISTURBANCE_GRAMMAR,
    Chirp,
    FileSignal,
    RandomSignal,
    Sine,
    disturbance_signal,
    parse_disturbance,
    random_streams,
)

FS = 2500.0


@pytest.mark.parametrize(
    "spec",
    [
        "sine:abc:1",
        "sine:30",
        "sine:30:1:2",
        "sine:-3:1",
        "random:",
        "random:0",
        "chirp:1:2",
        "noise:1",
        "",
        "file:",
        "sine:nan:1",
    ],
)
def test_bad_disturbance_spec_is_refused_with_the_grammar(spec):
    with pytest.raises(ParameterError) as err:
        parse_disturbance(spec)
    assert err.value.parameter == "disturbance"
    assert DISTURBANCE_GRAMMAR in str(err.value)


def test_disturbance_specs_parse_and_print_back():
    for spec, expected in [
        ("sine:33:0.3", Sine(33.0, 0.3)),
        ("random:0.1:500", RandomSignal(0.1, 500.0)),
        ("random:0.1", RandomSignal(0.1)),
        ("chirp:5:300:0.2", Chirp(5.0, 300.0, 0.2)),
    ]:
        assert parse_disturbance(spec) == expected
        assert parse_disturbance(spec).spec == spec
    assert parse_disturbance("file:C:/runs/d.npy").path == "C:/runs/d.npy"


def test_random_disturbance_has_its_rms_no_power_above_fmax_and_follows_the_seed():
    def signal(seed):
        return disturbance_signal(
            [RandomSignal(0.2, 300.0)], fs=FS, oversample=4, n_samples=20000, seed=seed
        )

    w = signal(1)
    assert np.sqrt(np.mean(w**2)) == pytest.approx(0.2, rel=1e-12)
    f, p = welch(w, fs=4 * FS, nperseg=4096)
    assert p[f > 400].max() < 1e-6 * p[f < 250].mean()
    np.testing.assert_array_equal(w, signal(1))
    assert not np.array_equal(w, signal(2))


def test_file_signal_is_zero_after_its_end_and_chirp_sweeps():
    samples = np.arange(1.0, 6.0)
    w = disturbance_signal(
        [FileSignal("d.csv").with_samples(samples[:, None])], fs=FS, oversample=2, n_samples=5
    )
    np.testing.assert_array_equal(w, [1, 2, 3, 4, 5, 0, 0, 0, 0, 0, 0])
    sweep = disturbance_signal([Chirp(10.0, 100.0, 0.5)], fs=FS, oversample=1, n_samples=5000)
    assert np.abs(sweep).max() == pytest.approx(0.5, rel=1e-3) and sweep[0] == pytest.approx(0)


def test_a_sine_is_its_closed_form_at_the_fine_rate():
    w = disturbance_signal([Sine(33.2, 0.3)], fs=FS, oversample=8, n_samples=1000)
    t = np.arange(8001) / (8 * FS)
    np.testing.assert_allclose(w, 0.3 * np.sin(2 * np.pi * 33.2 * t), rtol=0, atol=1e-13)


def test_disturbances_are_summed_and_each_random_one_has_its_own_stream():
    kwargs = dict(fs=FS, oversample=2, n_samples=4000, seed=9)
    a, b = RandomSignal(0.1), RandomSignal(0.2, 300.0)
    both = disturbance_signal([a, b], **kwargs)
    # the second stream does not depend on the first signal's kind
    alone = disturbance_signal([Sine(10.0, 1.0), b], **kwargs) - disturbance_signal(
        [Sine(10.0, 1.0)], **kwargs
    )
    np.testing.assert_allclose(both - disturbance_signal([a], **kwargs), alone, atol=1e-14)
    streams = random_streams(9, 2)
    assert len(streams) == 3


def test_signals_at_or_above_the_fine_nyquist_frequency_are_refused():
    for item in (Sine(FS, 0.1), RandomSignal(0.1, FS), Chirp(0.0, FS, 0.1)):
        with pytest.raises(ParameterError, match="Nyquist") as err:
            disturbance_signal([item], fs=FS, oversample=2, n_samples=100)
        assert err.value.parameter == "disturbances"


def test_file_signals_need_their_samples_and_one_finite_column():
    with pytest.raises(DataError, match="not loaded"):
        disturbance_signal([FileSignal("d.npy")], fs=FS, oversample=1, n_samples=4)
    for bad in (np.zeros((2, 3)), [np.nan], []):
        with pytest.raises(DataError, match="one column"):
            FileSignal("d.npy").with_samples(bad)


def test_leaving_the_sines_out_keeps_every_other_signal_and_its_random_stream():
    items = [Sine(5.0, 1.0), RandomSignal(0.3), Sine(12.0, 0.5), RandomSignal(0.1, 40.0)]
    kwargs = dict(fs=100.0, oversample=4, n_samples=500, seed=9)
    every = disturbance_signal(items, **kwargs)
    rest = disturbance_signal(items, include_sines=False, **kwargs)
    sines = disturbance_signal([items[0], items[2]], **kwargs)
    np.testing.assert_allclose(rest + sines, every, rtol=0, atol=1e-14)
    assert np.abs(rest).max() > 0.1
    with pytest.raises(ParameterError):  # still checked against the fine rate
        disturbance_signal([Sine(300.0, 1.0)], include_sines=False, **kwargs)
