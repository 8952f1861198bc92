"""Convergence certificate of an update law, computed before an update is applied.

Every law reduces, per joint, to u_{k+1} = M[u_k] + L[s_k] where the signal s_k the learning
filter acts on responds to the memory as s_k = (...) - P[u_k]; ``law.contraction_terms(joint)``
names M, L and what P must be (w, the closed loop, for De Luca-Paesano-Ulivi and reference
learning; Kavli's P from feedforward to position). Two tests:

* frequency domain: contraction(f) = |M(f) - L(f) P(f)| up to Nyquist (1989 eq. 6, 1992 eq. 9,
  Kavli eq. 12), worst case over a set of plant models and over the corners (and optionally the
  interior) of amplitude/phase windows (Kavli section 4.2). It is evaluated on a grid that
  resolves the models (``frequency_grid``: log-spaced, the trial's DFT frequencies, points at
  and around every pole and zero, delay ripples), then every local maximum is refined between
  grid points and the band edges found by root finding (``peak_search``);
* finite trial: the lifted map T = lifted(M) - lifted(L) lifted(P) of the implemented filters
  (edges included) for the actual trial length, matrix-free (``lifted_operator``): spectral
  radius (converges at all?) and largest singular value (monotone in the 2-norm?). For short
  trials the two tests can disagree.

The verdicts are those of ``verdict`` (per (joint, model) and overall, the worst).
"""

from __future__ import annotations

import dataclasses
import enum
from typing import Mapping, Optional, Tuple

import numpy as np

from . import filters, frequency_grid as grids, lifted_operator, peak_search, systems
from .amplitude_phase_window import AmplitudePhaseWindow
from .trial import ILCInputError
from .verdict import VERDICTS, judge

__all__ = ["VERDICTS", "Verdict", "KAVLI_MARGIN", "AmplitudePhaseWindow", "JointCertificate",
           "Certificate", "certify", "certify_filters", "combine", "models_per_joint",
           "frequency_grid", "contraction", "contraction_response", "converged_error_ratio",
           "bands_above"]

KAVLI_MARGIN = float(1.0 / np.sqrt(2.0))


class Verdict(enum.StrEnum):
    """A certificate's verdict (``VERDICTS``, in this order; ``verdict`` says when each is given).

    A ``str``: each member equals its value, so it compares with the verdicts the certificates,
    the stored reports and ``ilc analyze``'s JSON carry as strings, and serialises as one.
    """

    CONVERGES_MONOTONICALLY = "converges_monotonically"
    CONVERGES = "converges"
    MAY_DIVERGE = "may_diverge"


def frequency_grid(sample_period, n_points: int = 2001, f_min: float = 0.0) -> np.ndarray:
    """Linear grid from f_min to Nyquist inclusive (for plots and explicit grids; the
    certificate's own grid is ``frequency_grid.resolving_grid``).

    Parameters
    ----------
    sample_period : float
        s; Nyquist is 0.5 / sample_period.
    n_points : int, optional
        Number of frequencies, >= 2 (default 2001).
    f_min : float, optional
        First frequency in Hz (default 0).

    Returns
    -------
    numpy.ndarray
        Frequencies in Hz.
    """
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


def contraction_response(memory_filter, learning_filter, plant, freqs_hz,
                         sample_period) -> np.ndarray:
    """Complex M(f) - L(f) P(f) (its modulus is the contraction).

    Parameters
    ----------
    memory_filter, learning_filter : filter
        M and L, evaluated as implemented (anything ``filters.as_filter`` takes, or a
        response sampled on ``freqs_hz``).
    plant : model or array_like
        P, as given: continuous models at jw up to Nyquist, or its response on ``freqs_hz``.
    freqs_hz : array_like
        Frequencies in Hz.
    sample_period : float
        s.

    Returns
    -------
    numpy.ndarray
        Complex M - L P per frequency.
    """
    freqs = systems.check_frequencies(freqs_hz)
    period = systems.check_sample_period(sample_period)
    memory = _filter_response(memory_filter, freqs, period)
    return memory - (_filter_response(learning_filter, freqs, period)
                     * _response(plant, freqs, period))


def contraction(memory_filter, learning_filter, plant, freqs_hz, sample_period) -> np.ndarray:
    """|M(f) - L(f) P(f)|, the contraction; < 1 at every frequency for convergence.

    Parameters and evaluation as ``contraction_response``.

    Returns
    -------
    numpy.ndarray
        The contraction per frequency.
    """
    return np.abs(contraction_response(memory_filter, learning_filter, plant, freqs_hz,
                                       sample_period))


def converged_error_ratio(memory_filter, learning_filter, plant, freqs_hz,
                          sample_period) -> np.ndarray:
    """|e_inf / e_uncompensated| = |(1 - M)/(1 - M + L P)| per frequency.

    De Luca-Ulivi 1992 eq. (10) divided by the error without learning (1 - w) y_d; Kavli's
    eq. (13) divided by (1 - P) d - Q v. Both reduce to the same ratio.

    Parameters
    ----------
    memory_filter, learning_filter, plant, freqs_hz, sample_period
        As ``contraction_response`` takes them.

    Returns
    -------
    numpy.ndarray
        The ratio per frequency; NaN where 1 - M + L P is zero.
    """
    freqs = systems.check_frequencies(freqs_hz)
    period = systems.check_sample_period(sample_period)
    memory = _filter_response(memory_filter, freqs, period)
    return _error_ratio(memory, _filter_response(learning_filter, freqs, period)
                        * _response(plant, freqs, period))


def _error_ratio(memory, loop):
    denominator = 1.0 - memory + loop
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.abs((1.0 - memory) / denominator)
    return np.where(np.abs(denominator) > 0, ratio, np.nan)


def bands_above(freqs_hz, values, threshold) -> list:
    """The bands where sampled ``values`` exceed ``threshold``.

    Crossings are interpolated linearly; the certificate finds its crossings on the response
    itself (``peak_search``).

    Parameters
    ----------
    freqs_hz : array_like
        Increasing frequencies in Hz.
    values : array_like
        One value per frequency.
    threshold : float
        The level to exceed.

    Returns
    -------
    list of [float, float]
        [[low_hz, high_hz], ...].
    """
    return peak_search.bands_above(None, freqs_hz, values, threshold)


@dataclasses.dataclass
class JointCertificate:
    """The certificate of one joint on one plant model (or window corner).

    Attributes
    ----------
    name : str
        The joint.
    model : str
        Which model of the joint's set, or which window corner.
    freqs_hz, contraction : numpy.ndarray
        The grid and |M - L P| on it.
    max_contraction, max_contraction_hz : float
        The largest contraction (refined between grid points) and where it is.
    bands_above_1, bands_above_margin : list of [float, float]
        Where the contraction exceeds 1 and the margin.
    margin : float
        The margin of the verdict (``KAVLI_MARGIN`` by default).
    lifted_spectral_radius, lifted_max_singular_value : float or None
        Of the finite-trial map, when the lifted test ran.
    n_samples : int or None
        The trial length of the lifted test.
    verdict : str
        One of ``VERDICTS``.
    summary : str
        The verdict in words.
    """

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
    # every local maximum of the contraction, refined between grid points (frequency order)
    refined_peaks: Tuple[peak_search.RefinedPeak, ...] = ()
    max_contraction_tolerance_hz: float = 0.0
    lifted: Optional[lifted_operator.LiftedFigures] = None
    lifted_note: str = ""    # why the lifted test did not run for this entry, if it did not

    def to_dict(self, include_curves: bool = False) -> dict:
        data = {
            "name": self.name, "model": self.model,
            "max_contraction": float(self.max_contraction),
            "max_contraction_hz": float(self.max_contraction_hz),
            "max_contraction_tolerance_hz": float(self.max_contraction_tolerance_hz),
            "refined_peaks": [peak.to_dict() for peak in self.refined_peaks],
            "bands_above_1": self.bands_above_1, "bands_above_margin": self.bands_above_margin,
            "margin": float(self.margin),
            "lifted_spectral_radius": self.lifted_spectral_radius,
            "lifted_max_singular_value": self.lifted_max_singular_value,
            "lifted_structure": None if self.lifted is None else self.lifted.structure,
            "lifted_methods": None if self.lifted is None else {
                "spectral_radius": self.lifted.spectral_radius_method,
                "max_singular_value": self.lifted.singular_value_method,
                "lanczos_steps": self.lifted.lanczos_steps},
            "n_samples": self.n_samples, "verdict": self.verdict, "summary": self.summary,
        }
        if self.lifted_note:
            data["lifted_note"] = self.lifted_note
        if include_curves:
            data["freqs_hz"] = self.freqs_hz.tolist()
            data["contraction"] = self.contraction.tolist()
            if self.error_ratio is not None:
                data["error_ratio"] = [None if not np.isfinite(v) else float(v)
                                       for v in self.error_ratio]
        return data


def unstable_poles(model, sample_period) -> str:
    """'' for a stable plant model, else its unstable poles in words (continuous: Re s > 0;
    discrete: |z| > 1). Poles on the axis (an integrator) are not called unstable here."""
    if isinstance(model, systems.TransferFunction):
        poles = np.roots(np.trim_zeros(model.den, "f")) if model.den.size > 1 else np.zeros(0)
        growing = poles[poles.real > 1e-9 * np.maximum(np.abs(poles), 1.0)]
        return ", ".join(f"{abs(pole.imag) / (2 * np.pi):.4g} Hz growing at {pole.real:.3g}/s"
                         for pole in growing if pole.imag >= 0)
    if isinstance(model, systems.DiscreteTransferFunction):
        poles = model.poles()
        growing = poles[np.abs(poles) > 1.0 + 1e-9]
        return ", ".join(f"{abs(np.angle(pole)) / (2 * np.pi * model.sample_period):.4g} Hz "
                         f"with |z| = {abs(pole):.4g}" for pole in growing if pole.imag >= 0)
    return ""


def _entry(name, model_name, freqs, curve, magnitude, margin, figures, note, ratio=None,
           unstable: str = "") -> JointCertificate:
    """One entry from its contraction on the grid, ``magnitude`` (any frequencies -> the same
    contraction, None for a curve known on the grid only) and its lifted figures."""
    peaks = tuple(peak_search.refine_peaks(magnitude, freqs, curve))
    top = max(peaks, key=lambda peak: peak.value)
    above_1 = peak_search.bands_above(magnitude, freqs, curve, 1.0, peaks)
    above_margin = peak_search.bands_above(magnitude, freqs, curve, margin, peaks)
    rho = None if figures is None else figures.spectral_radius
    sigma = None if figures is None else figures.max_singular_value
    n_samples = None if figures is None else figures.n_samples
    judged = judge(name, model_name, top.value, top.frequency_hz, above_1, above_margin, margin,
                   rho, sigma, n_samples, unstable)
    return JointCertificate(name, model_name, freqs, curve, top.value, top.frequency_hz, above_1,
                            above_margin, margin, rho, sigma, n_samples, judged.verdict,
                            judged.summary, ratio, peaks, top.tolerance_hz, figures, note)


def _lifted_figures(memory_filter, learning_filter, model, n_samples, period, plant_method):
    """(LiftedFigures, "") or (None, why not); figures without a spectral radius say why."""
    try:
        figures = lifted_operator.trial_map_figures(memory_filter, learning_filter, model,
                                                    n_samples, period, plant_method)
    except lifted_operator.LiftedUnavailable as error:
        return None, str(error)
    return figures, ("" if figures.spectral_radius is not None else figures.spectral_radius_method)


def certificate_grid(memory_filter, learning_filter, models, sample_period, n_samples=None,
                     log_points: int = grids.DEFAULT_LOG_POINTS) -> grids.FrequencyGrid:
    """The grid that resolves this law's filters and every model of ``models``."""
    objects = [memory_filter, learning_filter] + list(models.values()
                                                      if isinstance(models, Mapping) else [models])
    return grids.resolving_grid(sample_period, objects, n_samples, log_points)


def certify_filters(name, memory_filter, learning_filter, models, sample_period, freqs_hz=None,
                    n_samples=None, margin=KAVLI_MARGIN,
                    window: Optional[AmplitudePhaseWindow] = None, window_interior: bool = False,
                    plant_method: str = "zoh", refine: bool = True) -> list:
    """JointCertificates of one joint for each model of ``models`` (a model or {name: model}),
    plus the window's corners (and interior grid) if a window is given.

    Parameters
    ----------
    name : str
        The joint, named in the entries.
    memory_filter, learning_filter : filter
        M and L (anything ``filters.as_filter`` takes).
    models : model or mapping of str to model
        The plant model P, or a named set of models; a response sampled on ``freqs_hz``
        (array) has no lifted test.
    sample_period : float
        s.
    freqs_hz : array_like, optional
        None (default): the resolving grid of the filters and models (with the DFT
        frequencies of an ``n_samples`` trial), or the window's grid when a window is given.
    n_samples : int, optional
        Adds the lifted test for that trial length.
    margin : float, optional
        In (0, 1]; default ``KAVLI_MARGIN``.
    window : AmplitudePhaseWindow, optional
        Model uncertainty: its corners are certified too.
    window_interior : bool, optional
        Also the worst of the window's interior grid (default False).
    plant_method : str, optional
        How the lifted test discretises a continuous plant (default 'zoh').
    refine : bool, optional
        False keeps the grid's own maxima and linearly interpolated band edges.

    Returns
    -------
    list of JointCertificate
        One per model, then one per window corner (and the interior).

    Raises
    ------
    ILCInputError
        A margin outside (0, 1], no model and no window, or a window on another grid.
    """
    period = systems.check_sample_period(sample_period)
    margin = float(margin)
    if not 0.0 < margin <= 1.0:
        raise ILCInputError(f"margin must be in (0, 1], got {margin!r}")
    if n_samples is not None:
        n_samples = filters.check_n_samples(n_samples)
    if not isinstance(models, Mapping):
        models = {"model": models}
    if not models and window is None:
        raise ILCInputError(f"joint {name!r}: no plant model given")
    if freqs_hz is not None:
        freqs = systems.check_frequencies(freqs_hz)
    elif window is not None:
        freqs = window.freqs_hz
    else:
        freqs = certificate_grid(memory_filter, learning_filter, models, period,
                                 n_samples).freqs_hz
    memory = _filter_response(memory_filter, freqs, period)
    learning = _filter_response(learning_filter, freqs, period)

    def magnitude_of(plant_at):
        """|M - L P| at any frequencies, P given by ``plant_at`` (freqs -> response or None)."""
        if not refine:
            return None

        def magnitude(at):
            plant = plant_at(at)
            return np.abs(_filter_response(memory_filter, at, period)
                          - _filter_response(learning_filter, at, period) * plant)
        return magnitude

    entries = []
    for key, model in models.items():
        response = _response(model, freqs, period)
        # a response on the grid only, no lifted matrix
        evaluated = isinstance(model, (np.ndarray, list, tuple))
        figures, note = None, ""
        # (give an impulse response as systems.FIRFilter(h, T, origin=0) to get the lifted test)
        if n_samples is not None and not evaluated:
            figures, note = _lifted_figures(memory_filter, learning_filter, model, n_samples,
                                            period, plant_method)
        magnitude = None if evaluated else magnitude_of(
            lambda at, model=model: _response(model, at, period))
        entries.append(_entry(name, key, freqs, np.abs(memory - learning * response), magnitude,
                              margin, figures, note, _error_ratio(memory, learning * response),
                              unstable_poles(model, period)))
    if window is not None:
        if window.freqs_hz.shape != freqs.shape or not np.allclose(window.freqs_hz, freqs):
            raise ILCInputError(f"joint {name!r}: "
                                f"the window is defined on a different frequency grid")
        off_grid = window.limits_at is not None
        for key, response in window.corners().items():
            magnitude = (magnitude_of(lambda at, key=key: window.corners_at(at)[key]) if off_grid
                         else None)
            entries.append(_entry(name, key, freqs, np.abs(memory - learning * response),
                                  magnitude, margin, None, ""))
        if window_interior:
            curve = np.abs(memory[None, :] - learning[None, :] * window.interior()).max(axis=0)
            magnitude = None
            if off_grid and refine:
                def magnitude(at):
                    corner_grid = window.interior_at(at)
                    return np.abs(_filter_response(memory_filter, at, period)[None, :]
                                  - _filter_response(learning_filter, at, period)[None, :]
                                  * corner_grid).max(axis=0)
            entries.append(_entry(name, "window interior (worst of grid)", freqs, curve, magnitude,
                                  margin, None, ""))
    return entries


@dataclasses.dataclass
class Certificate:
    """A law's certificate: every (joint, model) entry and the worst verdict.

    Attributes
    ----------
    entries : list of JointCertificate
        One per joint and model (and window corner).
    verdict : str
        The worst entry's verdict, one of ``VERDICTS``.
    summary : str
        The worst entry's summary.
    grid : frequency_grid.GridComposition or None
        What the frequency grid was made of, when known.
    """

    entries: list
    verdict: str
    summary: str
    grid: Optional[grids.GridComposition] = None

    def joint_verdicts(self) -> dict:
        """The worst verdict per joint: {joint: verdict}."""
        result = {}
        for entry in self.entries:
            previous = result.get(entry.name)
            if previous is None or VERDICTS.index(entry.verdict) > VERDICTS.index(previous):
                result[entry.name] = entry.verdict
        return result

    def worst(self) -> JointCertificate:
        """The entry with the worst verdict (the largest contraction among equals)."""
        return max(self.entries, key=lambda entry: (VERDICTS.index(entry.verdict),
                                                    entry.max_contraction))

    def to_dict(self, include_curves: bool = False) -> dict:
        data = {"verdict": self.verdict, "summary": self.summary,
                "joint_verdicts": self.joint_verdicts(),
                "entries": [entry.to_dict(include_curves) for entry in self.entries]}
        if self.grid is not None:
            data["grid"] = self.grid.to_dict()
        return data


def combine(entries, grid: Optional[grids.GridComposition] = None) -> Certificate:
    """One certificate from entries, its verdict and summary the worst entry's.

    Parameters
    ----------
    entries : sequence of JointCertificate
        At least one.
    grid : frequency_grid.GridComposition, optional
        What the grid was made of.

    Returns
    -------
    Certificate

    Raises
    ------
    ILCInputError
        No entries.
    """
    if not entries:
        raise ILCInputError("no certificate entries")
    worst = max(entries, key=lambda entry: (VERDICTS.index(entry.verdict), entry.max_contraction))
    return Certificate(list(entries), worst.verdict, worst.summary, grid)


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
        raise ILCInputError(f"certify: no plant model for joint(s) {missing}: the per-joint "
                            f"plants mapping has models for {have} only (one model or one model "
                            f"set for all joints has no joint names as keys)")
    return {joint: plants[joint] for joint in joints}


def certify(law, plants, sample_period, joints=None, freqs_hz=None, n_samples=None,
            margin=KAVLI_MARGIN, windows=None, window_interior: bool = False,
            plant_method: str = "zoh", refine: bool = True) -> Certificate:
    """Certificate of ``law`` (anything with ``contraction_terms(joint)``) for each joint.

    Parameters
    ----------
    law : laws.UpdateLaw
        The law; its ``contraction_terms`` give M, L and which P they need.
    plants : model or mapping
        {joint: model or {model_name: model}} with an entry for every joint, or one model /
        one named model set {model_name: model} for every joint in ``joints``; see
        ``models_per_joint`` for how the forms are told apart.
    sample_period : float
        s.
    joints : sequence of str, optional
        The joints to certify; None: the keys of the per-joint ``plants``.
    freqs_hz : array_like, optional
        None (default): each joint's resolving grid (``certificate_grid``).
    n_samples : int, optional
        Adds the lifted finite-trial test for that trial length.
    margin : float, optional
        In (0, 1]; default ``KAVLI_MARGIN``.
    windows : AmplitudePhaseWindow or mapping of str to it, optional
        One window for every joint, or {joint: window} (a joint left out has no window).
    window_interior, plant_method, refine
        As ``certify_filters`` takes them.

    Returns
    -------
    Certificate
        Every joint's entries; the verdict is the worst.

    Raises
    ------
    ILCInputError
        No joints, a joint without a model, or a law with no LTI learning filter.
    """
    joint_models = models_per_joint(plants, joints)
    if not joint_models:
        raise ILCInputError("certify: no joints")
    entries = []
    for joint, models in joint_models.items():
        terms = law.contraction_terms(joint)
        if terms.learning_filter is None:
            raise ILCInputError(f"{getattr(law, 'name', type(law).__name__)}: "
                                f"no linear time-invariant learning filter to certify "
                                f"({terms.plant})")
        window = windows.get(joint) if isinstance(windows, Mapping) else windows
        entries.extend(certify_filters(joint, terms.memory_filter, terms.learning_filter, models,
                                       sample_period, freqs_hz, n_samples, margin, window,
                                       window_interior, plant_method, refine))
    return combine(entries)
