"""The whole pipeline in-process, as a notebook runs it: model -> measure -> identify -> design
-> discretize -> run, on objects, with the command line's defaults.

    python examples/api_pipeline.py            # the README's one-filter pipeline, about 10 s

It prints what ``ppftool show`` would: the identified modes, the filter, the sampled loop's
gain margin and the reduction of a 33.2 Hz sine. The numbers are those of

    ppftool model | ppftool measure | ppftool identify | ppftool design --target 33 \\
      | ppftool discretize --fs 2500 | ppftool run --disturbance sine:33.2:0.3

(``tests/test_api_pipeline.py`` holds the two to 1e-12).
"""

import ppftool as ppf


def pipeline(
    modes: int = 20,
    duration: float = 800.0,
    nperseg: int = 131072,
    targets_hz=(33.0,),
    fs: float = 2500.0,
    disturbance: str = "sine:33.2:0.3",
    run_duration: float = 8.0,
) -> dict:
    """Every stage's result, keyed by stage name, for the thesis beam with ``modes`` modes."""
    beam = ppf.build_model(ppf.BeamParameters(modes=modes))

    # the analyzer's board gain is the model's signal chain, as `ppftool measure` takes it
    settings = ppf.MeasureSettings(
        duration=duration, nperseg=nperseg, adc_gain=beam.parameters.adc_gain
    )
    frf = ppf.measure_frf(beam.system, settings)

    # the estimate's averages and window, as the command line passes /measure's
    identified = ppf.identify_modes(
        frf.freq_hz, frf.H, frf.coherence, n_averages=frf.n_averages, window=frf.window
    )

    # the design works on the identified plant; its disturbance is the control path's modal part
    plant = ppf.plant_from_state_space(identified.system)
    design = ppf.design_filters(plant, list(targets_hz), fs=fs)

    z = ppf.discretize_filters(
        design.filters,
        design.sign,
        identified_plant=identified.system,
        truth_plant=beam.system,
        design_poles=design.pole_rows(),
        settings=ppf.DiscretizeSettings(fs=fs),
        feedthrough_compensation=design.feedthrough_compensation,
    )

    # the truth beam in the loop, with the converters of the model's signal chain
    run = ppf.simulate(
        ppf.plant_from_state_space(beam.system),
        z.controller,
        fs=fs,
        sign=z.sign,
        disturbances=[ppf.parse_disturbance(disturbance)],
        settings=ppf.RunSettings(
            duration=run_duration, delay=z.settings.delay, adc_gain=beam.parameters.adc_gain
        ),
        mode_freq_hz=beam.freq_hz,
        target_hz=[f.target_hz for f in design.filters],
        feedthrough_compensation=z.feedthrough_compensation,
    )
    return {"model": beam, "measure": frf, "identify": identified, "design": design,
            "discretize": z, "run": run}  # fmt: skip


def main() -> None:
    stages = pipeline()
    identified, design, z, run = (stages[k] for k in ("identify", "design", "discretize", "run"))
    print("identified modes, Hz:", " ".join(f"{f:.2f}" for f in identified.modes.freq_hz))
    for f in design.filters:
        print(f"filter: {f.freq_hz:.2f} Hz, zeta {f.zeta:.3f}, gain {f.gain:.5g}")
    print(f"continuous gain margin {design.gain_margin:.3f}")
    print(f"sampled loop at {z.settings.fs:g} Hz, truth plant: gain margin "
          f"{z.truth.gain_margin:.3f}")  # fmt: skip
    for sine in run.metrics.sines:
        print(f"{sine.freq_hz:g} Hz sine: reduction {sine.reduction_db:.2f} dB")


if __name__ == "__main__":
    main()
