"""ppftool: Positive Position Feedback vibration control, from an analytic beam to a sampled loop.

The Python API runs every stage in-process, on objects; the ``ppftool`` command runs the same
functions and maps their results to HDF5 stage files. One linear-system type, :class:`System`,
carries plants and controllers, continuous and sampled; every function that takes one also takes
a ``control.StateSpace``, a ``scipy.signal`` system or ``(A, B, C, D)``.

==========  ========================================================================================
stage       functions and types
==========  ========================================================================================
model       :class:`BeamParameters`, :func:`build_model` -> :class:`BeamModel`
measure     :class:`MeasureSettings`, :func:`measure_frf` -> :class:`MeasureResult`
identify    :class:`IdentifySettings`, :func:`identify_modes` -> :class:`Identification`
design      :func:`plant_from_state_space` -> :class:`Plant`; :func:`design_filters` ->
            :class:`PpfDesign` (its :class:`PpfFilter` s, its certificate: :func:`certify`)
discretize  :class:`DiscretizeSettings`, :func:`discretize_filters` -> :class:`Discretization`
run         :func:`parse_disturbance`, :class:`RunSettings`, :func:`simulate` -> :class:`RunResult`
update      :func:`frequency_measurement` or :func:`identified_measurement`,
            :class:`UpdateSettings`, :func:`update_model` -> :class:`UpdateResult`
files       :func:`read_stage_file`, :func:`new_stage_file`, :func:`with_stage`,
            :func:`write_stage_file`
exchange    :func:`read_frf`, :func:`read_records`, :func:`read_plant` (another tool's file as a
            stage group: ``with_stage(sf, imported.stage, imported.record, imported.parameters)``);
            :func:`export_bytes` (a stage file's results as CSV, ``.mat`` or UFF 58)
systems     :class:`System` (plants and controllers, continuous and sampled), :func:`as_system`
errors      :class:`PpfError` and its kinds :class:`ParameterError`, :class:`DataError`,
            :class:`StageFileError`, :class:`UnstableError`, :class:`HarmfulDesignError`
==========  ========================================================================================

``examples/api_pipeline.py`` runs the whole pipeline this way; docs/API.md describes it. Names are
imported on first use, so ``import ppftool`` stays cheap for the command line.

Examples
--------
>>> import ppftool
>>> beam = ppftool.build_model(ppftool.BeamParameters(modes=4))
>>> round(float(beam.freq_hz[1]), 1)
33.2
"""

from importlib import import_module as _import_module

# the one place the version is written: pyproject.toml reads it from here (importlib.metadata
# would cost every command about 50 ms of start-up)
__version__ = "0.1.0"

# public name -> the module that defines it
_API = {
    "System": "ppftool.numerics.system",
    "as_system": "ppftool.numerics.system",
    "BeamParameters": "ppftool.model",
    "BeamModel": "ppftool.model",
    "build_model": "ppftool.model",
    "MeasureSettings": "ppftool.measure",
    "MeasureResult": "ppftool.measure",
    "measure_frf": "ppftool.measure",
    "IdentifySettings": "ppftool.identify",
    "Identification": "ppftool.identify",
    "identify_modes": "ppftool.identify",
    "Plant": "ppftool.numerics.plant",
    "PpfFilter": "ppftool.numerics.continuous_loop",
    "plant_from_state_space": "ppftool.numerics.plant",
    "certify": "ppftool.numerics.continuous_loop",
    "design_filters": "ppftool.design",
    "PpfDesign": "ppftool.design",
    "DiscretizeSettings": "ppftool.discretize",
    "Discretization": "ppftool.discretize",
    "discretize_filters": "ppftool.discretize",
    "parse_disturbance": "ppftool.run",
    "RunSettings": "ppftool.run",
    "RunResult": "ppftool.run",
    "simulate": "ppftool.run",
    "frequency_measurement": "ppftool.update_pairing",
    "identified_measurement": "ppftool.update_pairing",
    "UpdateSettings": "ppftool.update",
    "UpdateResult": "ppftool.update",
    "update_model": "ppftool.update",
    "read_stage_file": "ppftool.stagefile",
    "write_stage_file": "ppftool.stagefile",
    "new_stage_file": "ppftool.stagefile",
    "with_stage": "ppftool.stagefile",
    "read_frf": "ppftool.exchange.frf",
    "read_records": "ppftool.exchange.records",
    "read_plant": "ppftool.exchange.plant",
    "export_bytes": "ppftool.exchange.export",
    "PpfError": "ppftool.errors",
    "ParameterError": "ppftool.errors",
    "DataError": "ppftool.errors",
    "StageFileError": "ppftool.errors",
    "UnstableError": "ppftool.errors",
    "HarmfulDesignError": "ppftool.errors",
}

__all__ = ["__version__", *_API]


def __getattr__(name: str):
    """Import a public name's module on first use (PEP 562)."""
    if name not in _API:
        raise AttributeError(f"module 'ppftool' has no attribute {name!r}")
    value = getattr(_import_module(_API[name]), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
