"""The ``model`` stage: the analytic beam with piezoelectric patch pairs and a strain-gauge bridge.

Chapter 4 of the thesis, by modal expansion. A patch pair (opposite poling on the two faces)
driven with V volts adds the bending moment M = E_p d31 b_p (h + t_p) V over its length
(uniform-strain model, Crawley & de Luis 1987; the patches massless and stiffless as in the
thesis, or stepping the beam under them: :mod:`ppftool.model_beam`), so
mode n receives the modal force -M (psi_n'(x2) - psi_n'(x1)). The full bending bridge measures the
surface strain -(h/2) w'' averaged over its gauge length: y = V_bridge GF G_amp (-(h/2)) (w'(g2) -
w'(g1)) / l_g. With the default gauge length equal to the patch length and the same centre the
sensor is exactly collocated with the control pair, so every control->sensor residue has one sign
and poles and zeros interlace.

Modes left out by truncation still respond quasi-statically. Their contribution is the exact static
gain (the beam's ``static_slope_change``, the exact static solution) minus the static gain of the
retained modes, and it enters as the feedthrough ``D`` (static correction), so the DC gain is exact
whatever ``modes`` is.

State vector: per mode ``[q_n, dq_n/dt]`` (2x2 blocks ``[[0, 1], [-w^2, -2 zeta w]]``), followed
by the two states of the optional smoothing filter (a 2nd-order low-pass between the DAC and the
control patch). Inputs ``[control_volts, disturbance_volts]`` (DAC-side volts, before the power
amplifier), output ``[sensor_volts]`` (strain-amplifier output); as a
:class:`~ppftool.numerics.system.System` (:attr:`BeamModel.system`) the ports are named
``control``, ``disturbance`` and ``sensor``.
"""

import json
from dataclasses import asdict, dataclass, field, fields

import numpy as np

from ppftool.errors import ParameterError, require_instance
from ppftool.model_beam import beam_of
from ppftool.model_checks import check_parameters, read_zeta_file
from ppftool.model_options import parse_field
from ppftool.numerics.beam import ModeSet
from ppftool.numerics.beam_sections import SectionModes
from ppftool.numerics.converters import ADC_GAIN
from ppftool.numerics.modal import modal_blocks
from ppftool.numerics.statespace import frequency_response, transmission_zeros, upper_half
from ppftool.numerics.system import System
from ppftool.units import LENGTH_UNITS_M

INCH = LENGTH_UNITS_M["in"]

#: The thesis's measured damping of modes 2-6 (Table 6.1); other modes take DEFAULT_ZETA.
THESIS_ZETA = (0.01, 0.0078, 0.0141, 0.0117, 0.0085, 0.0030)
DEFAULT_ZETA = 0.01

#: The ``/model`` group's ``input_names`` and ``output_names`` (DAC-side and sensor volts).
INPUT_NAMES = ("control_volts", "disturbance_volts")
OUTPUT_NAMES = ("sensor_volts",)
#: The same ports as named on :attr:`BeamModel.system`.
_PORTS = {"inputs": ("control", "disturbance"), "outputs": ("sensor",)}


@dataclass(frozen=True)
class BeamParameters:
    """Every parameter of the analytic model, SI units; defaults are the thesis beam.

    Positions are measured from the left support. ``None`` means "derived": the disturbance pair
    14 in from the right end, the sensor at the actuator centre, the gauge length equal to the
    patch length, the patch width equal to the beam width. :meth:`resolved` fills them in.
    Each field is the ``model`` option of the same name (``patch_length`` is ``--patch-length``).

    Attributes
    ----------
    length, width, thickness : float
        The aluminium beam, m (thesis: 37 in x 3 in x 1/8 in).
    youngs, density : float
        Its Young's modulus, Pa, and density, kg/m^3.
    modes : int
        Modes kept in the state space (1 to :data:`~ppftool.model_checks.MAX_MODES`, 400); the
        others enter as the static correction.
    zeta : float or tuple of float
        Modal damping ratios: one for every mode, or one per mode from mode 1 (the thesis's
        measured values by default; modes beyond the list take 0.01).
    actuator_at, disturbance_at, sensor_at : float or None
        Centres of the control patch pair, the disturbance patch pair and the strain gauge, m.
    patch_length, patch_width, patch_thickness : float or None
        Each PZT patch, m.
    patch_youngs, d31 : float
        The PZT's modulus, Pa, and strain coefficient, m/V (negative for PZT-5A).
    gauge_length, gauge_factor : float
        The length the bridge averages strain over, m, and the gauge factor.
    support_stiffness : float
        Rotational spring at each support, N m/rad (0: pinned; large: clamped).
    support_stiffness_left, support_stiffness_right : float or None
        The rotational spring at x = 0 and at x = L, N m/rad (``None``: ``support_stiffness``).
    translational_stiffness_left, translational_stiffness_right : float or None
        A translational spring at each support, N/m (``None``: rigid, the thesis's supports).
    support_coupling : float
        End coupling Kc, N m/rad: the strain energy gains Kc (w'(L) - w'(0))^2 / 2, a clamp
        gripping the beam axially off its neutral axis (docs/MODEL.md); it stiffens the
        symmetric modes alone.
    stepped_patches : bool
        Give both patch pairs their mass and stiffness (the beam is stepped under each pair);
        ``False`` (the thesis's model): the patches are massless and stiffless.
    patch_density : float
        The PZT's density, kg/m^3 (PZT-5A: 7800), when ``stepped_patches``.
    added_mass, added_mass_at : float, float or None
        A point mass, kg (glue, wires, a clamp; translational inertia only), and its position,
        m (``None``: mid-span).
    bridge_volts, strain_gain : float
        The bridge excitation, V, and the strain amplifier's gain.
    adc_gain, amp_gain : float
        The A/D board's gain before the converter, and the power amplifier's PZT volts per DAC
        volt.
    smoothing_hz, smoothing_zeta : float or None
        A second-order low-pass after the DAC (``None``: off), Hz, and its damping ratio.

    Examples
    --------
    >>> p = BeamParameters(modes=4, zeta=(0.02,)).resolved()
    >>> round(p.disturbance_at, 4), p.gauge_length == p.patch_length
    (0.5842, True)
    >>> p.damping()
    array([0.02, 0.02, 0.02, 0.02])
    """

    length: float = 37 * INCH
    width: float = 3 * INCH
    thickness: float = INCH / 8
    youngs: float = 70e9
    density: float = 2700.0
    modes: int = 20
    zeta: tuple[float, ...] = THESIS_ZETA
    actuator_at: float = 6 * INCH
    disturbance_at: float | None = None
    sensor_at: float | None = None
    patch_length: float = 1 * INCH
    patch_width: float | None = None
    patch_thickness: float = 0.19e-3  # PSI-5A4E sheet, 0.0075 in
    patch_youngs: float = 66e9  # PZT-5A, Y11 at constant field
    d31: float = -190e-12  # PZT-5A, m/V
    gauge_length: float | None = None
    gauge_factor: float = 2.165  # Micro-Measurements CEA-13-062UW-350 (thesis ch. 5)
    support_stiffness: float = 0.0
    bridge_volts: float = 5.0  # bridge excitation
    strain_gain: float = 1000.0  # strain amplifier
    adc_gain: float = ADC_GAIN  # A/D board amplifier (PPF_T8.C ADCGAIN); used by the converters
    amp_gain: float = 30.0  # power amplifier and transformer, PZT volts per DAC volt
    smoothing_hz: float | None = None  # 2nd-order low-pass after the DAC; None = off
    smoothing_zeta: float = 0.7071
    support_stiffness_left: float | None = None
    support_stiffness_right: float | None = None
    translational_stiffness_left: float | None = None
    translational_stiffness_right: float | None = None
    stepped_patches: bool = False
    patch_density: float = 7800.0  # PZT-5A
    added_mass: float = 0.0
    added_mass_at: float | None = None
    support_coupling: float = 0.0

    @classmethod
    def from_options(cls, options: dict) -> "BeamParameters":
        """Build from option values as typed by a user (strings with units, lists as text).

        Parameters
        ----------
        options : dict
            Keys are field names (``patch_length``) or option spellings (``patch-length``, as in
            a TOML ``[model]`` table); values are numbers or text (``"37in"``, ``"0.01,0.02"``);
            ``None`` values are skipped. ``zeta_file`` names a file of damping ratios
            (:func:`~ppftool.model_checks.read_zeta_file`), read into ``zeta`` here.

        Returns
        -------
        BeamParameters
            Validated and resolved.

        Raises
        ------
        ParameterError
            Naming the field of an unknown key or a bad value (``zeta_file`` with ``zeta``).
        DataError
            Naming the zeta file (and its line): unreadable, or not damping ratios.

        Examples
        --------
        >>> p = BeamParameters.from_options({"length": "940mm", "patch-length": "1in", "modes": 8})
        >>> p.length, p.patch_length, p.modes
        (0.94, 0.0254, 8)
        """
        known = {f.name for f in fields(cls)} | {"zeta_file"}
        values = {}
        for key, value in options.items():
            name = key.lstrip("-").replace("-", "_")
            if name not in known:
                raise ParameterError(
                    name, f"unknown model parameter (known: {', '.join(sorted(known))})"
                )
            if value is None:
                continue
            values[name] = str(value) if name == "zeta_file" else parse_field(name, value, name)
        if "zeta_file" in values:
            if "zeta" in values:
                raise ParameterError(
                    "zeta_file", "give the damping as --zeta or as a file, not both"
                )
            modes = values.get("modes", cls.modes)
            values["zeta"] = read_zeta_file(values.pop("zeta_file"), modes, DEFAULT_ZETA)
        return cls(**values).resolved()

    def resolved(self) -> "BeamParameters":
        """A copy with the derived (``None``) fields filled in, validated."""
        try:
            derived = dict(
                disturbance_at=self.length - 14 * INCH
                if self.disturbance_at is None
                else self.disturbance_at,
                sensor_at=self.actuator_at if self.sensor_at is None else self.sensor_at,
                gauge_length=self.patch_length if self.gauge_length is None else self.gauge_length,
                patch_width=self.width if self.patch_width is None else self.patch_width,
                support_stiffness_left=_given(self.support_stiffness_left, self.support_stiffness),
                support_stiffness_right=_given(
                    self.support_stiffness_right, self.support_stiffness
                ),
                added_mass_at=self.length / 2
                if self.added_mass_at is None and self.added_mass > 0
                else self.added_mass_at,
            )
        except TypeError:  # a field that is not a number: validate names it
            self.validate()
            raise
        zeta = tuple(np.atleast_1d(self.zeta).tolist())  # one ratio for every mode, or one each
        params = BeamParameters(**{**asdict(self), **derived, "zeta": zeta})
        params.validate(derived={name for name in derived if getattr(self, name) is None})
        return params

    def validate(self, derived: set[str] = frozenset()) -> None:
        """Raise :class:`ParameterError` naming the first bad field.

        ``derived`` names the fields :meth:`resolved` filled in: a derived position that leaves
        the beam is blamed on the option it was derived from (``--length`` for the disturbance
        pair, ``--actuator-at`` for the gauge).

        Examples
        --------
        >>> try:
        ...     BeamParameters(length=0.3).resolved()
        ... except ParameterError as error:
        ...     print(error.parameter)
        length
        """
        check_parameters(self, derived, BeamParameters())

    def damping(self) -> np.ndarray:
        """Modal damping ratios for modes 1..modes (a list shorter than modes is padded)."""
        if len(self.zeta) == 1:
            return np.full(self.modes, self.zeta[0])
        z = np.full(self.modes, DEFAULT_ZETA)
        n = min(self.modes, len(self.zeta))
        z[:n] = self.zeta[:n]
        return z


def _given(value, default):
    return default if value is None else value


@dataclass(frozen=True)
class BeamModel:
    """The analytic model: modes, modal input/output vectors and the state space.

    Attributes
    ----------
    parameters : BeamParameters
        The resolved parameters.
    freq_hz, zeta : ndarray (N,)
        Natural frequencies (Hz) and modal damping ratios.
    b_control, b_disturbance : ndarray (N,)
        Modal inputs: generalized force on mass-normalised mode n per volt at that input (DAC side).
    c_sensor : ndarray (N,)
        Sensor volts per unit of mass-normalised modal displacement q_n.
    static_correction : ndarray (2,)
        Feedthrough of the truncated modes for [control, disturbance] -> sensor.
    A, B, C, D : ndarray
        The state space, inputs ``INPUT_NAMES``, output ``OUTPUT_NAMES``; :attr:`system` is the
        same as a :class:`~ppftool.numerics.system.System`.

    Examples
    --------
    >>> m = build_model(BeamParameters(modes=3))
    >>> m.system.inputs, m.A.shape, [round(float(f), 1) for f in m.freq_hz]
    (('control', 'disturbance'), (6, 6), [8.3, 33.2, 74.7])
    """

    parameters: BeamParameters
    freq_hz: np.ndarray
    zeta: np.ndarray
    b_control: np.ndarray
    b_disturbance: np.ndarray
    c_sensor: np.ndarray
    static_correction: np.ndarray
    A: np.ndarray = field(repr=False)
    B: np.ndarray = field(repr=False)
    C: np.ndarray = field(repr=False)
    D: np.ndarray = field(repr=False)

    @property
    def omega(self) -> np.ndarray:
        """Natural frequencies, rad/s."""
        return 2 * np.pi * self.freq_hz

    @property
    def system(self) -> System:
        """The state space as a :class:`~ppftool.numerics.system.System`, continuous.

        Inputs ``("control", "disturbance")`` (DAC-side volts), output ``("sensor",)`` (volts at
        the strain amplifier): the ``/model`` group's ``input_names`` and ``output_names``.

        Examples
        --------
        >>> beam = build_model(BeamParameters(modes=4))
        >>> beam.system.inputs, beam.system.outputs, beam.system.n_states
        (('control', 'disturbance'), ('sensor',), 8)
        >>> plant = beam.system.select(inputs=["control"])
        """
        return System(self.A, self.B, self.C, self.D, **_PORTS)

    def frf(self, freq_hz) -> np.ndarray:
        """Complex FRF from [control, disturbance] to sensor, shape (F, 2)."""
        return frequency_response(self.A, self.B, self.C, self.D, freq_hz)[:, 0, :]

    def zeros(self) -> np.ndarray:
        """Transmission zeros of control -> sensor, one per conjugate pair (Im > 0), by |z|."""
        return upper_half(transmission_zeros(self.A, self.B[:, :1], self.C, self.D[:, :1]))

    def dc_gain(self) -> np.ndarray:
        """Static gain of [control, disturbance] -> sensor (the exact static solution)."""
        return (self.C @ np.linalg.solve(-self.A, self.B) + self.D).ravel()


def build_model(params: BeamParameters | None = None) -> BeamModel:
    """Build the analytic model (the ``model`` stage).

    Parameters
    ----------
    params : BeamParameters, optional
        Defaults to the thesis beam.

    Examples
    --------
    >>> m = build_model()
    >>> round(float(m.freq_hz[19]))
    3320
    """
    p = require_instance(params or BeamParameters(), BeamParameters, "params").resolved()
    beam = beam_of(p)  # uniform (analytic) or sectioned: one interface
    modes = beam.modes(p.modes)
    h, tp = p.thickness, p.patch_thickness
    moment_per_volt = p.patch_youngs * p.d31 * p.patch_width * (h + tp) * p.amp_gain
    sensor_per_slope = -p.bridge_volts * p.gauge_factor * p.strain_gain * h / 2

    def patch(centre):
        return (centre - p.patch_length / 2, centre + p.patch_length / 2)

    gauge = (p.sensor_at - p.gauge_length / 2, p.sensor_at + p.gauge_length / 2)
    c_sensor = sensor_per_slope * _sensed_curvature(modes, gauge)
    b = np.array(
        [
            -moment_per_volt * _slope_difference(modes, patch(x))
            for x in (p.actuator_at, p.disturbance_at)
        ]
    )
    omega2 = modes.omega**2
    # exact static gain minus what the retained modes give statically: the truncated modes' share
    exact_static = np.array(
        [
            sensor_per_slope
            * moment_per_volt
            * beam.static_slope_change(patch(x), gauge)
            / _gauge_scale(gauge)
            for x in (p.actuator_at, p.disturbance_at)
        ]
    )
    static_correction = exact_static - (b * c_sensor / omega2).sum(axis=1)

    zeta = p.damping()
    A, B, C, D = _state_space(modes.omega, zeta, b, c_sensor, static_correction, p)
    return BeamModel(
        parameters=p,
        freq_hz=modes.omega / (2 * np.pi),
        zeta=zeta,
        b_control=b[0],
        b_disturbance=b[1],
        c_sensor=c_sensor,
        static_correction=static_correction,
        A=A,
        B=B,
        C=C,
        D=D,
    )


def _slope_difference(modes: ModeSet | SectionModes, span) -> np.ndarray:
    slopes = modes.shape(list(span), derivative=1)
    return slopes[:, 1] - slopes[:, 0]


def _gauge_scale(gauge) -> float:
    """Length that turns a slope difference into a mean curvature (1 for a point gauge)."""
    return gauge[1] - gauge[0] if gauge[1] > gauge[0] else 1.0


def _sensed_curvature(modes: ModeSet | SectionModes, gauge) -> np.ndarray:
    """Mean curvature of each mode over the gauge (point curvature for a zero-length gauge)."""
    if gauge[1] > gauge[0]:
        return _slope_difference(modes, gauge) / _gauge_scale(gauge)
    return modes.shape([gauge[0]], derivative=2)[:, 0]


def _state_space(omega, zeta, b, c, static_correction, p: BeamParameters) -> System:
    """The modal blocks of the beam, then the optional smoothing filter before the control patch."""
    beam = modal_blocks(omega, zeta, b.T, c[None, :], static_correction.reshape(1, 2), **_PORTS)
    if p.smoothing_hz is None:
        return beam
    A, B, C, D = beam
    n = A.shape[0]
    # smoothing filter  wf^2 / (s^2 + 2 zf wf s + wf^2)  between the DAC and the control patch
    wf, zf = 2 * np.pi * p.smoothing_hz, p.smoothing_zeta
    Af = np.array([[0.0, 1.0], [-(wf**2), -2 * zf * wf]])
    Bf = np.array([0.0, wf**2])
    A2 = np.zeros((n + 2, n + 2))
    A2[:n, :n] = A
    A2[n:, n:] = Af
    A2[:n, n] = B[:, 0]  # the filter output (its first state) drives the control patch
    B2 = np.zeros((n + 2, 2))
    B2[:n, 1] = B[:, 1]
    B2[n:, 0] = Bf
    C2 = np.hstack([C, [[D[0, 0], 0.0]]])
    D2 = np.array([[0.0, D[0, 1]]])
    return System(A2, B2, C2, D2, **_PORTS)


def model_record(model: BeamModel) -> dict:
    """The ``/model`` group's content (see docs/FORMAT.md).

    The parameters travel in the group's ``parameters`` attribute (JSON), which every stage group
    carries; :func:`model_from_record` reads them back from there.
    """
    p = model.parameters
    zeros = model.zeros()
    return {
        "mode_n": np.arange(1, p.modes + 1),
        "freq_hz": model.freq_hz,
        "zeta": model.zeta,
        "b_control": model.b_control,
        "b_disturbance": model.b_disturbance,
        "c_sensor": model.c_sensor,
        "static_correction": model.static_correction,
        "zeros": zeros,
        "dc_gain": model.dc_gain(),
        "A": model.A,
        "B": model.B,
        "C": model.C,
        "D": model.D,
        "input_names": list(INPUT_NAMES),
        "output_names": list(OUTPUT_NAMES),
        "state_layout": "per mode [q_n, dq_n/dt], then smoothing-filter states"
        if p.smoothing_hz
        else "per mode [q_n, dq_n/dt]",
    }


def model_from_record(record: dict) -> BeamModel:
    """Rebuild a :class:`BeamModel` from a ``/model`` group as read by ``stagefile``."""
    stored = json.loads(record["parameters"])
    stored["zeta"] = tuple(np.atleast_1d(stored["zeta"]).tolist())
    for end in ("left", "right"):  # a uniform beam's record leaves them out (parameters_record)
        stored.setdefault(f"support_stiffness_{end}", stored.get("support_stiffness"))
    params = BeamParameters(**stored)
    return BeamModel(
        parameters=params,
        freq_hz=record["freq_hz"],
        zeta=record["zeta"],
        b_control=record["b_control"],
        b_disturbance=record["b_disturbance"],
        c_sensor=record["c_sensor"],
        static_correction=record["static_correction"],
        A=record["A"],
        B=record["B"],
        C=record["C"],
        D=record["D"],
    )


def model_adc_gain(record: dict) -> float:
    """The A/D board's gain a ``/model`` group gives ``measure`` and ``run``.

    An imported plant's ``adc_gain`` attribute, else the ``adc_gain`` of the beam parameters
    (the group's ``parameters`` JSON), else the thesis board's :data:`ADC_GAIN`.

    Examples
    --------
    >>> model_adc_gain({"adc_gain": 1.0}), model_adc_gain({"parameters": '{"adc_gain": 2.5}'})
    (1.0, 2.5)
    >>> model_adc_gain({}) == ADC_GAIN
    True
    """
    if record.get("adc_gain") is not None:
        return float(record["adc_gain"])
    return float(json.loads(record.get("parameters") or "{}").get("adc_gain", ADC_GAIN))


@dataclass(frozen=True)
class ModelFigureData:
    """What the model figure draws: the FRFs on a log grid and the mode table (``disturbance``
    is ``None`` for a plant with the control input alone, an imported one)."""

    freq_hz: np.ndarray
    control: np.ndarray
    disturbance: np.ndarray | None
    mode_freq_hz: np.ndarray
    mode_zeta: np.ndarray
    zero_freq_hz: np.ndarray


def group_figure_data(record: dict, points: int = 4000) -> ModelFigureData:
    """The model figure's data of a ``/model`` group, native or imported, from its ``A, B, C,
    D``, ``freq_hz``, ``zeta`` and ``zeros`` (as ``stagefile`` reads them): FRFs from 0.5 x the
    first mode to 1.15 x the last, dense enough to resolve every peak."""
    system = System(record["A"], record["B"], record["C"], record["D"])
    freq_hz, zeta, zeros = record["freq_hz"], record["zeta"], record["zeros"]
    # without an oscillatory mode (an imported plant may have none): 1 Hz to 1 kHz
    lo, hi = (0.5 * freq_hz[0], 1.15 * freq_hz[-1]) if len(freq_hz) else (1.0, 1e3)
    grid = np.geomspace(lo, hi, points)
    # add points around each pole so the plotted peaks reach their true height
    near = [f * (1 + z * np.linspace(-3, 3, 25)) for f, z in zip(freq_hz, zeta)]
    grid = np.unique(np.concatenate([grid, *near]))
    H = system.frequency_response(grid)[:, 0, :]
    disturbance = H[:, 1] if H.shape[1] > 1 else None
    zero_hz = np.abs(zeros) / (2 * np.pi)
    return ModelFigureData(grid, H[:, 0], disturbance, freq_hz, zeta, zero_hz)
