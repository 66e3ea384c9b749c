"""The ``update`` stage: fit the beam model's parameters to a measurement.

:func:`update_model` adjusts the parameters ``--fit`` names (:mod:`ppftool.update_parameters`)
until the model's natural frequencies (and, with ``use``, its control-path zeros, DC gain and
feedthrough) match the measured ones (:mod:`ppftool.update_pairing`), by
``scipy.optimize.least_squares`` (trust-region reflective, within bounds, its forward-difference
Jacobian) on the residuals weighted by the measurement's own standard deviations:
``(f_model - f_measured) / std`` per paired mode and zero, ``(g_model - g_measured) /
(gain_std |g_measured|)`` for the DC gain and the feedthrough (``gain_std`` of the DC gain's
magnitude, as the feedthrough may be near 0).

How the fit runs, what its uncertainty is and what it cannot fix: :mod:`ppftool.update_fit`.

Pairing: the measured modes are paired at the start and again after each fit; the fit is
repeated while the pairing changes (at most :data:`MAX_PAIRINGS` times).

"""

from dataclasses import dataclass, field

import numpy as np

from ppftool.errors import DataError, ParameterError, require_instance
from ppftool.model import BeamModel, BeamParameters, build_model
from ppftool.update_fit import TIE, Fit, covariance, fit_from, restarts
from ppftool.update_pairing import PAIR_TOLERANCE, Measurement, monotone_pairs
from ppftool.update_parameters import coordinates, option_name, parse_fit, parse_start

USES = ("poles", "zeros", "dc", "feedthrough")
"""What ``--use`` may name: the data fitted."""


@dataclass(frozen=True)
class UpdateSettings:
    """What :func:`update_model` fits and how.

    Attributes
    ----------
    fit : str or tuple of str
        The parameters, as ``--fit`` names them (``"youngs/density,support-stiffness"``).
    use : tuple of str
        The data fitted, among :data:`USES`; ``poles`` always.
    start : str or dict
        Start values (``"youngs=69e9"``), overriding the nominal model's.
    frequency_std : float
        Percent: the standard deviation of each ``--frequencies`` value, and of an identified
        mode without its own.
    gain_std : float
        Percent of the measured DC gain's magnitude: the standard deviation of the DC gain and
        of the feedthrough.
    pair_tolerance : float
        See :data:`ppftool.update_pairing.PAIR_TOLERANCE`.
    restarts : bool
        Also fit from :func:`restarts`' other starts and keep the best fit (False: from the
        start alone).

    Examples
    --------
    >>> UpdateSettings(fit="youngs/density", use=("poles", "dc")).validate()
    >>> UpdateSettings(fit="youngs", use=("phase",)).validate()
    Traceback (most recent call last):
    ...
    ppftool.errors.ParameterError: use: unknown data 'phase' (known: poles, zeros, dc, feedthrough)
    """

    fit: str | tuple = ()
    use: tuple[str, ...] = ("poles",)
    start: str | dict = field(default_factory=dict)
    frequency_std: float = 0.5
    gain_std: float = 1.0
    pair_tolerance: float = PAIR_TOLERANCE
    restarts: bool = True

    def validate(self) -> None:
        """Raise :class:`ParameterError` naming the first bad field."""
        parse_fit(self.fit)
        for item in self.use:
            if item not in USES:
                raise ParameterError("use", f"unknown data {item!r} (known: {', '.join(USES)})")
        for name in ("frequency_std", "gain_std", "pair_tolerance"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ParameterError(name, f"must be a number > 0 (got {value!r})")


@dataclass(frozen=True)
class FittedParameter:
    """One fitted parameter: its option name, value before and after, one standard deviation
    (``None`` when not identifiable: the value is then its start)."""

    name: str
    before: float
    value: float
    std: float | None
    identifiable: bool


@dataclass(frozen=True)
class PairedTable:
    """Measured against nominal and updated, one row per measured mode (or zero).

    ``model_index`` is the model's mode (zero) index, 0-based, -1 where unpaired (the model's
    columns are then NaN).
    """

    measured_hz: np.ndarray
    measured_std_hz: np.ndarray
    model_index: np.ndarray
    nominal_hz: np.ndarray
    updated_hz: np.ndarray

    @property
    def residual_hz(self) -> np.ndarray:
        """Updated minus measured, Hz, per paired row."""
        paired = self.model_index >= 0
        return self.updated_hz[paired] - self.measured_hz[paired]


@dataclass(frozen=True)
class UpdateResult:
    """What :func:`update_model` found.

    Attributes
    ----------
    parameters : tuple of FittedParameter
        In ``fit``'s order.
    correlation : ndarray (P, P)
        The fitted parameters' correlation (NaN in the rows and columns of those not
        identifiable).
    model : BeamModel
        The updated model.
    poles, zeros : PairedTable, PairedTable or None
        The measured modes (zeros with ``use`` zeros) against the nominal and updated model.
    gains : dict
        ``{"dc": (measured, nominal, updated), "feedthrough": (...)}`` for those used.
    chi_square, reduced_chi_square : float
        ``sum r^2`` of the weighted residuals at the solution, and over the degrees of freedom
        (NaN with none).
    degrees_of_freedom : int
        Residuals minus identifiable parameters.
    covariance_scaled : bool
        Whether the covariance was scaled by the reduced chi-square (it exceeded 1).
    evaluations : int
        Model evaluations of all the fits.
    pairings : int
        How many times the modes were paired.
    notes : tuple of str
        What the data cannot fix, and why.
    use : tuple of str
    source : str
        The measurement's source.
    """

    parameters: tuple
    correlation: np.ndarray
    model: BeamModel
    poles: PairedTable
    zeros: PairedTable | None
    gains: dict
    chi_square: float
    reduced_chi_square: float
    degrees_of_freedom: int
    covariance_scaled: bool
    evaluations: int
    pairings: int
    notes: tuple[str, ...]
    use: tuple[str, ...]
    source: str


class _Problem:
    """The residuals of one measurement against the model at ``theta``, for the fit."""

    def __init__(self, coords, measurement: Measurement, settings: UpdateSettings):
        self.coords, self.m, self.s = coords, measurement, settings
        self.pole_pairs = self.zero_pairs = None
        self.evaluations = 0

    def predict(self, theta) -> dict:
        """The model at ``theta``: frequencies, residue signs, zeros, gains."""
        self.evaluations += 1
        model = build_model(self.coords.parameters(theta))
        out = {"model": model, "freq_hz": model.freq_hz}
        # a smoothing filter turns the residues' phase above its corner: no sign check then
        smooth = model.parameters.smoothing_hz is not None
        out["sign"] = None if smooth else np.sign(model.b_control * model.c_sensor)
        if "zeros" in self.s.use:
            out["zeros_hz"] = np.sort(np.abs(model.zeros())) / (2 * np.pi)
        out["dc"] = float(model.dc_gain()[0])
        out["feedthrough"] = float(model.D[0, 0])
        return out

    def pair(self, theta) -> bool:
        """Pair the measurement with the model at ``theta``; whether the pairing changed."""
        p = self.predict(theta)
        tol = self.s.pair_tolerance
        poles = monotone_pairs(self.m.freq_hz, p["freq_hz"], tol, self.m.residue_sign, p["sign"])
        zeros = None
        if "zeros" in self.s.use and self.m.zeros_hz is not None and self.m.zeros_hz.size:
            zeros = monotone_pairs(self.m.zeros_hz, p["zeros_hz"], tol)
        changed = not (_same(poles, self.pole_pairs) and _same(zeros, self.zero_pairs))
        self.pole_pairs, self.zero_pairs = poles, zeros
        return changed

    def count(self) -> int:
        """How many weighted residuals there are."""
        n = int(np.count_nonzero(self.pole_pairs >= 0))
        if self.zero_pairs is not None:
            n += int(np.count_nonzero(self.zero_pairs >= 0))
        return n + sum(self.gain_used(k) for k in ("dc", "feedthrough"))

    def gain_used(self, key: str) -> bool:
        """Whether the DC gain or the feedthrough (``key``) is fitted: asked for and measured."""
        measured = self.m.dc_gain if key == "dc" else self.m.feedthrough
        return key in self.s.use and measured is not None and self.m.dc_gain not in (None, 0.0)

    def residuals(self, theta) -> np.ndarray:
        """The weighted residuals at ``theta`` (see the module docstring)."""
        p = self.predict(theta)
        parts = [
            _paired_residuals(self.m.freq_hz, self.m.std_freq_hz, p["freq_hz"], self.pole_pairs)
        ]
        if self.zero_pairs is not None:
            parts.append(
                _paired_residuals(
                    self.m.zeros_hz, self.m.zeros_std_hz, p["zeros_hz"], self.zero_pairs
                )
            )
        scale = self.s.gain_std / 100 * abs(self.m.dc_gain or 1.0)
        for key in ("dc", "feedthrough"):
            if self.gain_used(key):
                measured = self.m.dc_gain if key == "dc" else self.m.feedthrough
                parts.append(np.array([(p[key] - measured) / scale]))
        return np.concatenate(parts)


def _same(a, b) -> bool:
    if a is None or b is None:
        return a is None and b is None
    return a.shape == b.shape and bool(np.all(a == b))


def _paired_residuals(measured, std, model, pairs) -> np.ndarray:
    paired = pairs >= 0
    index = pairs[paired]
    if index.size and index.max() >= model.size:
        raise DataError("the model's zeros changed in number during the fit: fit without zeros")
    return (model[index] - measured[paired]) / std[paired]


def update_model(
    nominal: BeamParameters, measurement: Measurement, settings: UpdateSettings
) -> UpdateResult:
    """Fit ``settings.fit`` of the ``nominal`` beam to ``measurement`` (the ``update`` stage).

    Parameters
    ----------
    nominal : BeamParameters
        The model to start from.
    measurement : Measurement
        :func:`ppftool.update_pairing.identified_measurement` or ``frequency_measurement``.
    settings : UpdateSettings

    Returns
    -------
    UpdateResult

    Raises
    ------
    ParameterError
        A bad setting (an unknown ``fit`` name, a start outside the model's ranges).
    DataError
        Fewer paired measurements than parameters, or a fit that does not converge.

    Examples
    --------
    >>> from ppftool.update_pairing import frequency_measurement
    >>> truth = build_model(BeamParameters(modes=4, youngs=72e9))
    >>> data = frequency_measurement(truth.freq_hz, 0.1)
    >>> result = update_model(BeamParameters(modes=4), data, UpdateSettings(fit="youngs/density"))
    >>> fitted = result.parameters[0]
    >>> fitted.name, round(fitted.value * 2700 / 72e9, 9), fitted.identifiable
    ('youngs/density', 1.0, True)
    """
    settings = require_instance(settings, UpdateSettings, "settings")
    settings.validate()
    nominal = require_instance(nominal, BeamParameters, "nominal").resolved()
    names = parse_fit(settings.fit)
    coords = coordinates(nominal, names, parse_start(settings.start))
    problem = _Problem(coords, measurement, settings)
    nominal_prediction = problem.predict(coords.start)
    starts = restarts(coords) if settings.restarts else [coords.start]
    fits = []
    for k, theta in enumerate(starts):
        try:
            fits.append(fit_from(problem, coords, theta))
        except DataError:
            if k == 0:  # the given start's failure is the user's to hear; another is skipped
                raise
    lowest = min(fit.chi2 for fit in fits)
    # the first start (the given one first) within rounding of the lowest: a mirror image that
    # fits exactly as well does not replace the start's own side
    ties = [fit for fit in fits if fit.chi2 <= lowest * (1 + TIE) + TIE]
    best = ties[0]
    problem.pole_pairs, problem.zero_pairs = best.pole_pairs, best.zero_pairs
    notes = list(best.notes)
    if len(starts) > 1:
        worst = max(fit.chi2 for fit in fits)
        notes.append(
            f"fitted from {len(starts)} starts (the given one, the beam mirrored end for end, "
            f"and ends spread apart or a position mirrored, which the poles cannot tell apart): "
            f"the lowest chi-square {best.chi2:.4g} is kept"
            + (f", the highest ended at {worst:.4g}" if worst > best.chi2 * 1.01 else "")
        )
        if any(np.max(np.abs(fit.theta - best.theta), initial=0.0) > 1e-3 for fit in ties):
            notes.append(
                "another start fits exactly as well with other values (the beam's mirror "
                "image): the data cannot tell them apart, and the given start's side is kept"
            )
    return _result(problem, coords, best, nominal_prediction, notes)


def _result(problem, coords, fit: Fit, nominal, notes) -> UpdateResult:
    theta, free, jac, chi2 = fit.theta, fit.free, fit.jac, fit.chi2
    count = problem.count()
    cov, scaled = covariance(jac, free, chi2, count)
    std_theta = np.sqrt(np.abs(np.diag(cov)))
    std = coords.std_of_values(theta, std_theta)
    before, after = coords.values(coords.start), coords.values(theta)
    parameters = tuple(
        FittedParameter(
            option_name(name),
            float(before[k]),
            float(after[k] if free[k] else before[k]),
            float(std[k]) if free[k] else None,
            bool(free[k]),
        )
        for k, name in enumerate(coords.names)
    )
    with np.errstate(invalid="ignore", divide="ignore"):
        correlation = cov / np.outer(std_theta, std_theta)
    updated = problem.predict(theta)
    m = problem.m
    poles = _table(m.freq_hz, m.std_freq_hz, problem.pole_pairs, nominal, updated, "freq_hz")
    zeros = None
    if problem.zero_pairs is not None:
        zeros = _table(m.zeros_hz, m.zeros_std_hz, problem.zero_pairs, nominal, updated, "zeros_hz")
    gains = {
        key: (m.dc_gain if key == "dc" else m.feedthrough, nominal[key], updated[key])
        for key in ("dc", "feedthrough")
        if problem.gain_used(key)
    }
    dof = count - int(np.count_nonzero(free))
    return UpdateResult(
        parameters=parameters,
        correlation=correlation,
        model=updated["model"],
        poles=poles,
        zeros=zeros,
        gains=gains,
        chi_square=chi2,
        reduced_chi_square=chi2 / dof if dof > 0 else float("nan"),
        degrees_of_freedom=dof,
        covariance_scaled=scaled,
        evaluations=problem.evaluations,
        pairings=fit.pairings,
        notes=tuple(notes),
        use=tuple(problem.s.use),
        source=m.source,
    )


def _table(measured, std, pairs, nominal, updated, key) -> PairedTable:
    def column(prediction):
        values = np.full(measured.size, np.nan)
        paired = pairs >= 0
        values[paired] = prediction[key][pairs[paired]]
        return values

    return PairedTable(measured, std, pairs.copy(), column(nominal), column(updated))


def update_record(result: UpdateResult) -> dict:
    """The ``/model/update`` subgroup's content (see docs/FORMAT.md).

    Examples
    --------
    >>> from ppftool.update_pairing import frequency_measurement
    >>> data = frequency_measurement(build_model(BeamParameters(modes=3)).freq_hz, 0.5)
    >>> result = update_model(BeamParameters(modes=3), data, UpdateSettings("youngs"))
    >>> record = update_record(result)
    >>> record["names"].tolist(), record["modes"]["model_mode"].tolist(), record["source"]
    (['youngs'], [1, 2, 3], 'frequencies')
    """
    p = result.parameters
    record = {
        "names": np.array([q.name for q in p], dtype=str),
        "before": np.array([q.before for q in p]),
        "value": np.array([q.value for q in p]),
        "std": np.array([np.nan if q.std is None else q.std for q in p]),
        "identifiable": np.array([q.identifiable for q in p], dtype=bool),
        "correlation": np.asarray(result.correlation, dtype=float),
        "modes": _table_record(result.poles),
        "use": list(result.use),
        "source": result.source,
        "chi_square": float(result.chi_square),
        "reduced_chi_square": float(result.reduced_chi_square),
        "degrees_of_freedom": int(result.degrees_of_freedom),
        "covariance_scaled": bool(result.covariance_scaled),
        "evaluations": int(result.evaluations),
        "pairings": int(result.pairings),
        "notes": "\n".join(result.notes),
    }
    if result.zeros is not None:
        record["zeros"] = _table_record(result.zeros)
    for key, (measured, nominal, updated) in result.gains.items():
        record[f"measured_{key}"] = float(measured)
        record[f"nominal_{key}"] = float(nominal)
        record[f"updated_{key}"] = float(updated)
    return record


def _table_record(table: PairedTable) -> dict:
    return {
        "measured_hz": table.measured_hz,
        "measured_std_hz": table.measured_std_hz,
        "model_mode": table.model_index + 1,  # 1-based, 0 unpaired
        "nominal_hz": table.nominal_hz,
        "updated_hz": table.updated_hz,
    }
