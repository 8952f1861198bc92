"""The frequency grid of the certificate: one that resolves what the models and filters contain.

A contraction |M - L P| (or any response built from rational models, FIR filters and delays)
can only change quickly near a pole or a zero close to the imaginary axis (the unit circle for
discrete models), or oscillate at the period 1/tau of a delay tau. So the grid is the union of

* ``dc``: 0 Hz (|1 - alpha| and beta(0) = 1 live there);
* ``log_spaced``: a logarithmic grid from a low bound to Nyquist, for everything smooth;
* ``dft``: the trial's own DFT frequencies k / (N T), k = 0 .. N/2 (what a finite trial of N
  samples can contain; they also sample any delay ripple of period 1/tau finely, tau << N T);
* ``resonance``: for every pole and zero below Nyquist with natural frequency f_n and damping
  zeta, the point f_n, its damped and peak frequencies, and points at fractions and multiples
  of its half-power half-width zeta f_n around it (so even a zeta = 0.001 mode has points on
  its peak, not a whole grid step away from it);
* ``delay``: for every lead or delay tau (of a TransferFunction, a shift, a TimeLead), a linear
  grid of spacing 1 / (16 |tau|), so a ripple of the delay is never undersampled.

Between two neighbouring points the response then has at most one local maximum, which
``peak_search`` refines by a bounded 1-D search; bands above a threshold are found by root
finding on the same response.

The poles and zeros are read from the objects the certificate is given (``resonances``):
TransferFunction, DiscreteTransferFunction and FIRFilter models; the filters of
``ilc_core.filters``; and, for filters built on a model (a law's inverse model, a norm-optimal
gain), the model they hold in their ``model`` or ``plant`` attribute.
"""

from __future__ import annotations

import dataclasses
import numbers
from typing import Iterable, List, Optional, Tuple

import numpy as np

from . import filters, systems
from .trial import ILCInputError

GRID_KINDS = ("dc", "log_spaced", "dft", "resonance", "delay")
DEFAULT_LOG_POINTS = 1001
# The low end of the logarithmic part, as a fraction of Nyquist (0.0125 Hz at 400 us, 5e-4 Hz
# at 10 ms); lowered to a decade below the slowest pole or zero when one is slower.
LOW_BOUND_OF_NYQUIST = 1e-5
# Points around a resonance, in units of its half-power half-width zeta f_n.
_HALF_WIDTHS = (0.125, 0.25, 0.5, 1.0, 1.5, 2.0, 3.0, 5.0, 8.0, 16.0)
# A pole or zero exactly on the axis has no width: space its neighbours as if zeta were this.
_MIN_DAMPING = 1e-6
_DELAY_POINTS_PER_PERIOD = 16
_MAX_DELAY_POINTS = 50_000
_MERGE_RELATIVE = 1e-12


@dataclasses.dataclass(frozen=True)
class Resonance:
    """A pole or zero seen from the frequency axis: natural frequency and damping ratio
    (negative for an unstable pole or a non-minimum-phase zero: it is as sharp)."""

    frequency_hz: float
    damping: float


@dataclasses.dataclass(frozen=True)
class Features:
    """What the grid must resolve: resonances and delays (s) of the models and filters."""

    resonances: Tuple[Resonance, ...] = ()
    delays_s: Tuple[float, ...] = ()

    def __add__(self, other: "Features") -> "Features":
        return Features(self.resonances + other.resonances, self.delays_s + other.delays_s)


@dataclasses.dataclass(frozen=True)
class GridComposition:
    """How a grid was made: points per kind (a point may be of several kinds; ``n_points``
    counts distinct frequencies), its range, and how many resonances got points."""

    n_points: int
    points_per_kind: Tuple[Tuple[str, int], ...]
    low_hz: float
    high_hz: float
    n_resonances: int
    n_delays: int

    def to_dict(self) -> dict:
        return {"n_points": self.n_points, "kinds": dict(self.points_per_kind),
                "low_hz": self.low_hz, "high_hz": self.high_hz, "resonances": self.n_resonances,
                "delays": self.n_delays}


@dataclasses.dataclass(frozen=True)
class FrequencyGrid:
    freqs_hz: np.ndarray
    composition: GridComposition


def _from_s_roots(roots: np.ndarray) -> Tuple[Resonance, ...]:
    found = []
    for root in np.atleast_1d(roots):
        magnitude = abs(root)
        if not np.isfinite(magnitude) or magnitude == 0.0:
            continue  # an integrator or a differentiator: DC is on the grid anyway
        found.append(Resonance(float(magnitude / (2.0 * np.pi)), float(-root.real / magnitude)))
    return tuple(found)


def _from_z_roots(roots: np.ndarray, period: float) -> Tuple[Resonance, ...]:
    roots = np.atleast_1d(roots)
    roots = roots[np.abs(roots) > 0.0]  # z = 0: a pure delay, no frequency of its own
    # s = ln(z) / T maps the unit circle onto the axis up to Nyquist (z = -1 -> Nyquist)
    return _from_s_roots(np.log(roots.astype(complex)) / period)


def _polynomial_roots(coefficients) -> np.ndarray:
    coefficients = np.trim_zeros(np.asarray(coefficients, dtype=float), "f")
    return np.roots(coefficients) if coefficients.size > 1 else np.zeros(0)


def _discrete_features(num, den, period: float, shift_samples: int = 0) -> Features:
    resonances = (_from_z_roots(_polynomial_roots(num), period)
                  + _from_z_roots(_polynomial_roots(den), period))
    return Features(resonances, (abs(shift_samples) * period,) if shift_samples else ())


def features(obj, sample_period: float) -> Features:
    """The poles, zeros and delays of a model or filter, as the grid needs them."""
    period = systems.check_sample_period(sample_period)
    if obj is None or isinstance(obj, (numbers.Number, np.ndarray, list, tuple)):
        return Features()  # a gain, an evaluated response or a lifted matrix: nothing to place
    if isinstance(obj, systems.TransferFunction):
        resonances = (_from_s_roots(_polynomial_roots(obj.num))
                      + _from_s_roots(_polynomial_roots(obj.den)))
        return Features(resonances, (abs(obj.lead),) if obj.lead else ())
    if isinstance(obj, systems.DiscreteTransferFunction):
        return _discrete_features(obj.num, obj.den, obj.sample_period, obj.shift)
    if isinstance(obj, systems.FIRFilter):
        return _discrete_features(obj.taps, [1.0], obj.sample_period)
    if isinstance(obj, (filters.Cascade, filters.ParallelSum)):
        found = Features()
        for item in obj.filters:
            found = found + features(item, period)
        return found
    if isinstance(obj, filters.FIR):
        return _discrete_features(obj.taps, [1.0], period)
    if isinstance(obj, filters.TimeLead):
        return Features((), (abs(obj.seconds),) if obj.seconds else ())
    if isinstance(obj, (filters.CausalIIR, filters.ZeroPhaseIIR)):
        b, a = obj.coefficients(period)
        return _discrete_features(b, a, period)
    for attribute in ("model", "plant"):  # a filter built on a model has that model's features
        held = getattr(obj, attribute, None)
        if isinstance(held, (systems.TransferFunction, systems.DiscreteTransferFunction,
                             systems.FIRFilter)):
            return features(held, period)
    return Features()


def _resonance_points(resonance: Resonance, nyquist: float) -> np.ndarray:
    centre, zeta = resonance.frequency_hz, abs(resonance.damping)
    if centre > nyquist * (1.0 + 1e-9):
        return np.zeros(0)
    points = [centre]
    if zeta < 1.0:
        points.append(centre * np.sqrt(1.0 - zeta ** 2))          # damped frequency
        if zeta < np.sqrt(0.5):
            points.append(centre * np.sqrt(1.0 - 2.0 * zeta ** 2))  # peak of a second-order mode
    half_width = max(min(zeta, 1.0), _MIN_DAMPING) * centre
    offsets = np.array(_HALF_WIDTHS) * half_width
    points.extend(centre + offsets)
    points.extend(centre - offsets)
    points = np.array(points)
    return points[(points > 0.0) & (points <= nyquist)]


def _delay_points(delay: float, nyquist: float) -> np.ndarray:
    spacing = 1.0 / (_DELAY_POINTS_PER_PERIOD * delay)
    count = int(min(_MAX_DELAY_POINTS, np.ceil(nyquist / spacing) + 1))
    return np.linspace(0.0, nyquist, count)


def resolving_grid(sample_period: float, objects: Iterable = (), n_samples: Optional[int] = None,
                   log_points: int = DEFAULT_LOG_POINTS, low_hz: Optional[float] = None,
                   include: Iterable[float] = ()) -> FrequencyGrid:
    """The certificate's grid for ``objects`` (models and filters) at ``sample_period``, with
    the DFT frequencies of an ``n_samples`` trial, plus any frequencies in ``include``."""
    period = systems.check_sample_period(sample_period)
    if int(log_points) != log_points or log_points < 2:
        raise ILCInputError(f"log_points must be a whole number >= 2, got {log_points!r}")
    nyquist = 0.5 / period
    found = Features()
    for obj in objects:
        found = found + features(obj, period)
    in_band = [item for item in found.resonances
               if 0.0 < item.frequency_hz <= nyquist * (1.0 + 1e-9)]
    if low_hz is None:
        slowest = min((item.frequency_hz for item in in_band), default=nyquist)
        low_hz = min(LOW_BOUND_OF_NYQUIST * nyquist, 0.1 * slowest)
    if not 0.0 < low_hz < nyquist:
        raise ILCInputError(f"the grid's low bound must be in (0, {nyquist}) Hz, got {low_hz!r}")
    parts: List[Tuple[str, np.ndarray]] = [
        ("dc", np.zeros(1)),
        ("log_spaced", np.geomspace(low_hz, nyquist, int(log_points))),
    ]
    if n_samples is not None:
        n_samples = filters.check_n_samples(n_samples)
        parts.append(("dft", np.arange(n_samples // 2 + 1) / (n_samples * period)))
    resonance_points = [_resonance_points(item, nyquist) for item in in_band]
    parts.append(("resonance", np.concatenate(resonance_points) if resonance_points
                  else np.zeros(0)))
    delays = sorted({round(delay, 15) for delay in found.delays_s if delay > 0.0})
    delay_points = [_delay_points(delay, nyquist) for delay in delays]
    parts.append(("delay", np.concatenate(delay_points) if delay_points else np.zeros(0)))
    include = list(include)
    extra = systems.check_frequencies(include, "include") if include else np.zeros(0)
    freqs = np.unique(np.clip(np.concatenate([points for _, points in parts] + [extra]), 0.0,
                              nyquist))
    # one point where two kinds meet up to rounding: two values of one frequency a bit apart would
    # make a "local maximum" out of the last bit
    freqs = freqs[np.r_[True, np.diff(freqs) > _MERGE_RELATIVE * freqs[1:]]]
    composition = GridComposition(int(freqs.size),
                                  tuple((kind, int(points.size)) for kind, points in parts),
                                  float(low_hz), float(nyquist), len(in_band), len(delays))
    return FrequencyGrid(freqs, composition)


def given_grid(freqs_hz) -> FrequencyGrid:
    """A grid the caller chose: its points as they are."""
    freqs = systems.check_frequencies(freqs_hz)
    composition = GridComposition(int(np.unique(freqs).size), (("given", int(freqs.size)),),
                                  float(freqs.min()), float(freqs.max()), 0, 0)
    return FrequencyGrid(freqs, composition)
