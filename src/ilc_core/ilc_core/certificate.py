"""Convergence certificate of an update law, computed before an update is applied.

Every law reduces, per joint, to u_{k+1} = M[u_k] + L[s_k] where the signal s_k the learning
filter acts on responds to the memory as s_k = (...) - P[u_k]; ``law.contraction_terms(joint)``
names M, L and what P must be (w, the closed loop, for De Luca-Paesano-Ulivi and reference
learning; Kavli's P from feedforward to position). Two tests:

* frequency domain: contraction(f) = |M(f) - L(f) P(f)| on a grid up to Nyquist (1989 eq. 6,
  1992 eq. 9, Kavli eq. 12), worst case over a set of plant models and over the corners (and
  optionally the interior) of amplitude/phase windows (Kavli section 4.2);
* finite trial: the lifted map T = lifted(M) - lifted(L) lifted(P) of the implemented filters
  (edges included) for the actual trial length: spectral radius (converges at all?) and largest
  singular value (monotone in the 2-norm?). For short trials the two tests can disagree.

Verdicts, per (joint, model) and overall (worst):
  'converges_monotonically'  lifted sigma_max < 1 (or, without a lifted test, contraction < 1 everywhere);
  'converges'                spectral radius < 1 and contraction < 1, but sigma_max >= 1 (edge transients);
  'may_diverge'              spectral radius >= 1, or contraction >= 1 somewhere and no lifted
                             proof of monotone convergence (expect growth in that band).
"""

from __future__ import annotations

import dataclasses
from typing import Mapping, Optional

import numpy as np

from . import filters, lifted, systems
from .trial import ILCInputError

VERDICTS = ("converges_monotonically", "converges", "may_diverge")
KAVLI_MARGIN = float(1.0 / np.sqrt(2.0))
# |rho - 1| below this is "marginal": typically the first or last samples of a delayed loop,
# which no recorded signal can correct, kept (not learned) by a memory filter of gain 1 there.
_MARGINAL = 1e-9


def frequency_grid(sample_period, n_points: int = 2001, f_min: float = 0.0) -> np.ndarray:
    """Linear grid from f_min to Nyquist inclusive."""
    period = systems.check_sample_period(sample_period)
    if int(n_points) != n_points or n_points < 2:
        raise ILCInputError(f"n_points must be a whole number >= 2, got {n_points!r}")
    return np.linspace(float(f_min), 0.5 / period, int(n_points))


def _response(obj, freqs, period):
    """A plant model's own response (a continuous TransferFunction is evaluated at jw)."""
    if obj is None:
        raise ILCInputError("missing plant model")
    return systems.frequency_response(obj, freqs, period)


def _filter_response(obj, freqs, period):
    """A law filter's response as implemented by filters.as_filter (a continuous
    TransferFunction is the discretised filter that apply runs, not its ideal)."""
    if obj is None:
        raise ILCInputError("missing filter")
    if isinstance(obj, (np.ndarray, list, tuple)):
        return systems.frequency_response(obj, freqs, period)
    return filters.as_filter(obj).frequency_response(freqs, period)


def contraction_response(memory_filter, learning_filter, plant, freqs_hz, sample_period) -> np.ndarray:
    """Complex M(f) - L(f) P(f) (its modulus is the contraction). M and L are evaluated as
    implemented (``filters.as_filter``), P as given (continuous models at jw up to Nyquist)."""
    freqs = systems.check_frequencies(freqs_hz)
    period = systems.check_sample_period(sample_period)
    memory = _filter_response(memory_filter, freqs, period)
    return memory - _filter_response(learning_filter, freqs, period) * _response(plant, freqs, period)


def contraction(memory_filter, learning_filter, plant, freqs_hz, sample_period) -> np.ndarray:
    return np.abs(contraction_response(memory_filter, learning_filter, plant, freqs_hz, sample_period))


def converged_error_ratio(memory_filter, learning_filter, plant, freqs_hz, sample_period) -> np.ndarray:
    """|e_inf / e_uncompensated| = |(1 - M)/(1 - M + L P)| per frequency.

    De Luca-Ulivi 1992 eq. (10) divided by the error without learning (1 - w) y_d; Kavli's
    eq. (13) divided by (1 - P) d - Q v. Both reduce to the same ratio.
    """
    freqs = systems.check_frequencies(freqs_hz)
    period = systems.check_sample_period(sample_period)
    memory = _filter_response(memory_filter, freqs, period)
    loop = _filter_response(learning_filter, freqs, period) * _response(plant, freqs, period)
    denominator = 1.0 - memory + loop
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.abs((1.0 - memory) / denominator)
    return np.where(np.abs(denominator) > 0, ratio, np.nan)


def bands_above(freqs_hz, values, threshold) -> list:
    """[[low_hz, high_hz], ...] where ``values`` > ``threshold`` (crossings interpolated)."""
    freqs = np.asarray(freqs_hz, dtype=float)
    values = np.asarray(values, dtype=float)
    above = values > threshold
    bands = []
    index = 0
    while index < freqs.size:
        if not above[index]:
            index += 1
            continue
        start = index
        while index + 1 < freqs.size and above[index + 1]:
            index += 1
        stop = index
        low = freqs[start] if start == 0 else _crossing(freqs, values, start - 1, start, threshold)
        high = freqs[stop] if stop == freqs.size - 1 else _crossing(freqs, values, stop, stop + 1, threshold)
        bands.append([float(low), float(high)])
        index += 1
    return bands


def _crossing(freqs, values, i, j, threshold):
    if values[j] == values[i]:
        return freqs[i]
    return freqs[i] + (threshold - values[i]) / (values[j] - values[i]) * (freqs[j] - freqs[i])


def _limits(name, limits, freqs):
    low, high = limits
    arrays = []
    for value in (low, high):
        array = value(freqs) if callable(value) else value
        array = np.broadcast_to(np.asarray(array, dtype=float), freqs.shape).copy()
        if not np.all(np.isfinite(array)):
            raise ILCInputError(f"{name}: window limits contain NaN or infinite values")
        arrays.append(array)
    if np.any(arrays[0] > arrays[1]):
        raise ILCInputError(f"{name}: lower limit above upper limit")
    return arrays


@dataclasses.dataclass
class AmplitudePhaseWindow:
    """Per-frequency bounds on a plant: gain in [gain_low, gain_high], phase in degrees in
    [phase_low_deg, phase_high_deg] (Kavli Fig. 4). Extreme combinations are the four corners."""

    freqs_hz: np.ndarray
    gain_low: np.ndarray
    gain_high: np.ndarray
    phase_low_deg: np.ndarray
    phase_high_deg: np.ndarray

    @classmethod
    def around(cls, nominal, freqs_hz, gain_factor=(1.0, 1.0), phase_deg=(0.0, 0.0), sample_period=None):
        """Window around a nominal model: gain times [lo, hi], phase plus [lo, hi] degrees;
        limits are scalars, arrays over ``freqs_hz`` or callables of frequency."""
        freqs = systems.check_frequencies(freqs_hz)
        response = _response(nominal, freqs, sample_period)
        gain_lo, gain_hi = _limits("gain_factor", gain_factor, freqs)
        if np.any(gain_lo < 0):
            raise ILCInputError("gain_factor: must be >= 0")
        phase_lo, phase_hi = _limits("phase_deg", phase_deg, freqs)
        phase = np.degrees(np.unwrap(np.angle(response)))
        return cls(freqs, np.abs(response) * gain_lo, np.abs(response) * gain_hi, phase + phase_lo, phase + phase_hi)

    @classmethod
    def envelope(cls, models: Mapping, freqs_hz, sample_period=None):
        """Smallest window containing every model of ``models`` (unwrapped phases)."""
        freqs = systems.check_frequencies(freqs_hz)
        if not models:
            raise ILCInputError("envelope: no models given")
        responses = np.array([_response(model, freqs, sample_period) for model in models.values()])
        gains = np.abs(responses)
        phases = np.degrees(np.unwrap(np.angle(responses), axis=1))
        # keep every model on the same branch as the first at the lowest frequency
        phases -= 360.0 * np.round((phases[:, :1] - phases[:1, :1]) / 360.0)
        return cls(freqs, gains.min(0), gains.max(0), phases.min(0), phases.max(0))

    def corners(self) -> dict:
        result = {}
        for gain_name, gain in (("max gain", self.gain_high), ("min gain", self.gain_low)):
            for phase_name, phase in (("max phase", self.phase_high_deg), ("min phase", self.phase_low_deg)):
                result[f"window corner ({gain_name}, {phase_name})"] = gain * np.exp(1j * np.radians(phase))
        return result

    def interior(self, n_gain: int = 5, n_phase: int = 13) -> np.ndarray:
        """Responses on an n_gain x n_phase grid spanning the window, shape (n_gain*n_phase, n_freqs)."""
        gain_fraction = np.linspace(0.0, 1.0, n_gain)[:, None, None]
        phase_fraction = np.linspace(0.0, 1.0, n_phase)[None, :, None]
        gains = self.gain_low + gain_fraction * (self.gain_high - self.gain_low)
        phases = self.phase_low_deg + phase_fraction * (self.phase_high_deg - self.phase_low_deg)
        return (gains * np.exp(1j * np.radians(phases))).reshape(-1, self.freqs_hz.size)


@dataclasses.dataclass
class JointCertificate:
    name: str
    model: str
    freqs_hz: np.ndarray
    contraction: np.ndarray
    max_contraction: float
    max_contraction_hz: float
    bands_above_1: list
    bands_above_margin: list
    margin: float
    lifted_spectral_radius: Optional[float]
    lifted_max_singular_value: Optional[float]
    n_samples: Optional[int]
    verdict: str
    summary: str
    error_ratio: Optional[np.ndarray] = None

    def to_dict(self, include_curves: bool = False) -> dict:
        data = {
            "name": self.name, "model": self.model,
            "max_contraction": float(self.max_contraction), "max_contraction_hz": float(self.max_contraction_hz),
            "bands_above_1": self.bands_above_1, "bands_above_margin": self.bands_above_margin,
            "margin": float(self.margin),
            "lifted_spectral_radius": self.lifted_spectral_radius,
            "lifted_max_singular_value": self.lifted_max_singular_value,
            "n_samples": self.n_samples, "verdict": self.verdict, "summary": self.summary,
        }
        if include_curves:
            data["freqs_hz"] = self.freqs_hz.tolist()
            data["contraction"] = self.contraction.tolist()
            if self.error_ratio is not None:
                data["error_ratio"] = [None if not np.isfinite(v) else float(v) for v in self.error_ratio]
        return data


def _format_bands(bands):
    return ", ".join(f"{low:.3g}-{high:.3g} Hz" for low, high in bands)


def _judge(name, model, curve, freqs, margin, rho, sigma, n_samples):
    index = int(np.nanargmax(curve))
    peak, peak_hz = float(curve[index]), float(freqs[index])
    above_1, above_margin = bands_above(freqs, curve, 1.0), bands_above(freqs, curve, margin)
    frequency_ok = peak < 1.0
    marginal = rho is not None and abs(rho - 1.0) <= _MARGINAL
    if rho is not None and rho > 1.0 + _MARGINAL:
        verdict = "may_diverge"
        reason = (f"the lifted {n_samples}-sample map has spectral radius {rho:.4g} >= 1"
                  + ("" if not above_1 else f"; contraction above 1 in {_format_bands(above_1)}")
                  + ("" if above_1 else " although the frequency test passes: the trial edges (padding) cause it"))
    elif sigma is not None and sigma < 1.0:
        verdict = "converges_monotonically"
        reason = f"lifted sigma_max {sigma:.4g} < 1"
        if not frequency_ok:
            reason += (f" for {n_samples} samples, but the contraction exceeds 1 in {_format_bands(above_1)}:"
                       f" a longer trial may diverge")
    elif not frequency_ok:
        verdict = "may_diverge"
        reason = f"contraction reaches {peak:.4g} at {peak_hz:.4g} Hz, above 1 in {_format_bands(above_1)}"
        if marginal:
            reason += " (lifted spectral radius 1, marginal)"
        elif rho is not None:
            reason += f" (lifted spectral radius {rho:.4g} < 1: converges in theory after transient growth)"
    elif sigma is not None:
        verdict = "converges"
        reason = (f"spectral radius {rho:.4g} < 1 but sigma_max {sigma:.4g} >= 1: the error can grow for"
                  f" a few trials (edge transients) before it converges")
        if marginal:
            reason = (f"spectral radius 1 (marginal): a memory direction the learning signal cannot correct"
                      f" is kept at gain 1 (typically the first or last samples of a delayed loop; whatever the"
                      f" learning filter adds there accumulates trial after trial); sigma_max {sigma:.4g}")
    else:
        verdict = "converges_monotonically"
        reason = f"contraction < 1 at every frequency (max {peak:.4g} at {peak_hz:.4g} Hz)"
    if above_margin and verdict != "may_diverge":
        reason += f"; margin {margin:.3g} exceeded in {_format_bands(above_margin)}"
    summary = f"{name} [{model}]: {verdict.replace('_', ' ')}: {reason}"
    return peak, peak_hz, above_1, above_margin, verdict, summary


def certify_filters(name, memory_filter, learning_filter, models, sample_period, freqs_hz=None,
                    n_samples=None, margin=KAVLI_MARGIN, window: Optional[AmplitudePhaseWindow] = None,
                    window_interior: bool = False, plant_method: str = "zoh") -> list:
    """JointCertificates of one joint for each model of ``models`` (a model or {name: model}),
    plus the window's corners (and interior grid) if a window is given."""
    period = systems.check_sample_period(sample_period)
    freqs = frequency_grid(period) if freqs_hz is None else systems.check_frequencies(freqs_hz)
    margin = float(margin)
    if not 0.0 < margin <= 1.0:
        raise ILCInputError(f"margin must be in (0, 1], got {margin!r}")
    if n_samples is not None:
        n_samples = filters.check_n_samples(n_samples)
    if not isinstance(models, Mapping):
        models = {"model": models}
    if not models and window is None:
        raise ILCInputError(f"joint {name!r}: no plant model given")
    memory = _filter_response(memory_filter, freqs, period)
    learning = _filter_response(learning_filter, freqs, period)
    responses = {key: (model, _response(model, freqs, period)) for key, model in models.items()}
    if window is not None:
        if window.freqs_hz.shape != freqs.shape or not np.allclose(window.freqs_hz, freqs):
            raise ILCInputError(f"joint {name!r}: the window is defined on a different frequency grid")
        responses.update({key: (None, value) for key, value in window.corners().items()})
    entries = []
    for key, (model, response) in responses.items():
        curve = np.abs(memory - learning * response)
        rho = sigma = None
        # An array is an already evaluated response: it has no lifted matrix (give an
        # impulse response as systems.FIRFilter(h, T, origin=0) to get one).
        if n_samples is not None and model is not None and not isinstance(model, (np.ndarray, list, tuple)):
            matrix = lifted.trial_map(memory_filter, learning_filter, model, n_samples, period, plant_method)
            rho, sigma = lifted.spectral_radius(matrix), lifted.max_singular_value(matrix)
        judged = _judge(name, key, curve, freqs, margin, rho, sigma, n_samples if rho is not None else None)
        ratio = np.abs((1 - memory) / np.where(np.abs(1 - memory + learning * response) > 0,
                                                1 - memory + learning * response, np.nan))
        entries.append(JointCertificate(name, key, freqs, curve, judged[0], judged[1], judged[2], judged[3],
                                        margin, rho, sigma, n_samples if rho is not None else None,
                                        judged[4], judged[5], ratio))
    if window is not None and window_interior:
        grid = window.interior()
        curves = np.abs(memory[None, :] - learning[None, :] * grid)
        curve = curves.max(axis=0)
        judged = _judge(name, "window interior (worst of grid)", curve, freqs, margin, None, None, None)
        entries.append(JointCertificate(name, "window interior (worst of grid)", freqs, curve, *judged[:4],
                                        margin, None, None, None, judged[4], judged[5]))
    return entries


@dataclasses.dataclass
class Certificate:
    entries: list
    verdict: str
    summary: str

    def joint_verdicts(self) -> dict:
        result = {}
        for entry in self.entries:
            previous = result.get(entry.name)
            if previous is None or VERDICTS.index(entry.verdict) > VERDICTS.index(previous):
                result[entry.name] = entry.verdict
        return result

    def worst(self):
        return max(self.entries, key=lambda entry: (VERDICTS.index(entry.verdict), entry.max_contraction))

    def to_dict(self, include_curves: bool = False) -> dict:
        return {"verdict": self.verdict, "summary": self.summary, "joint_verdicts": self.joint_verdicts(),
                "entries": [entry.to_dict(include_curves) for entry in self.entries]}


def combine(entries) -> Certificate:
    if not entries:
        raise ILCInputError("no certificate entries")
    worst = max(entries, key=lambda entry: (VERDICTS.index(entry.verdict), entry.max_contraction))
    return Certificate(list(entries), worst.verdict, worst.summary)


def models_per_joint(plants, joints=None) -> dict:
    """{joint: model or {model_name: model}} from the forms ``certify`` takes ``plants`` in.

    The rule (a mapping's keys tell a per-joint mapping from a named model set):

    * not a mapping: one model for every joint of ``joints``;
    * a mapping none of whose keys is a joint of ``joints``: a named model set
      ``{model_name: model}`` for every joint;
    * a mapping with a key that is a joint of ``joints``: per joint, ``{joint: model or
      {model_name: model}}``; then every joint needs its own entry (ILCInputError naming the
      joints without a model and those with one), and keys of other joints are not used (a
      robot-wide mapping may hold joints the law does not learn);
    * ``joints`` None: ``plants`` must be the per-joint mapping, its keys are the joints.
    """
    if joints is None:
        if not isinstance(plants, Mapping) or not plants:
            raise ILCInputError("certify: give joints=[...] or plants as {joint_name: model}")
        return {str(joint): models for joint, models in plants.items()}
    joints = [str(joint) for joint in joints]
    if not isinstance(plants, Mapping) or not any(joint in plants for joint in joints):
        return {joint: plants for joint in joints}
    missing = [joint for joint in joints if joint not in plants]
    if missing:
        have = [joint for joint in joints if joint in plants]
        raise ILCInputError(f"certify: no plant model for joint(s) {missing}: the per-joint plants mapping has "
                            f"models for {have} only (one model or one model set for all joints has no joint "
                            f"names as keys)")
    return {joint: plants[joint] for joint in joints}


def certify(law, plants, sample_period, joints=None, freqs_hz=None, n_samples=None, margin=KAVLI_MARGIN,
            windows=None, window_interior: bool = False, plant_method: str = "zoh") -> Certificate:
    """Certificate of ``law`` (anything with ``contraction_terms(joint)``) for each joint.

    ``plants``: {joint: model or {model_name: model}} with an entry for every joint, or one
    model / one named model set {model_name: model} for every joint in ``joints``; see
    ``models_per_joint`` for how the forms are told apart. ``windows``: an
    AmplitudePhaseWindow for every joint, or {joint: window} (a joint left out has no window).
    ``n_samples`` adds the lifted finite-trial test for that trial length.
    """
    joint_models = models_per_joint(plants, joints)
    if not joint_models:
        raise ILCInputError("certify: no joints")
    entries = []
    for joint, models in joint_models.items():
        terms = law.contraction_terms(joint)
        if terms.learning_filter is None:
            raise ILCInputError(f"{getattr(law, 'name', type(law).__name__)}: no linear time-invariant learning "
                                f"filter to certify ({terms.plant})")
        window = windows.get(joint) if isinstance(windows, Mapping) else windows
        entries.extend(certify_filters(joint, terms.memory_filter, terms.learning_filter, models, sample_period,
                                       freqs_hz, n_samples, margin, window, window_interior, plant_method))
    return combine(entries)
