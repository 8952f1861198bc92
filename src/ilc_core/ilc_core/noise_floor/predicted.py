"""The predicted floor of a filter-pair law (De Luca-Paesano-Ulivi's alpha/beta, Kavli's L/B,
reference learning) on a loop with a non-repeating part.

The model. Per joint, every such law is v_{k+1} = M v_k + L s_k (``law.contraction_terms``), the
learned signal s_k = s_r - P v_k + n_k and the recorded error e_k = e_r - G_e v_k + d_k, where
s_r, e_r repeat and n_k, d_k are the non-repeating parts of one trial at a fixed memory (the same
noise, seen in the learning signal and in the error; for Kavli n = d). Assumptions:

* a linear loop (quantisation counts as additive white noise of variance step^2 / 12),
  time-invariant per joint, each joint on its own (the 1989 arm's joints are decoupled);
* n_k, d_k stationary from trial to trial, zero mean, independent between trials (within a trial
  they may be correlated with each other and in time, and the start-pose error makes them
  non-stationary along the trial: only their second moments enter).

Per frequency f, with a = M - L P (the certificate's contraction, |a| < 1):

* the repeating part converges to e_inf = (1 - M) / (1 - M + L P) e_r (the certificate's
  ``converged_error_ratio``), e_r the first trial's repeating error (zero memory);
* the memory's non-repeating part v~ obeys v~_{k+1} = a v~_k + L n_k; with n independent between
  trials its stationary spectrum is |L|^2 S_n / (1 - |a|^2). The error's non-repeating part is
  d_k - G_e v~_k, where v~_k holds n_{k-1}, n_{k-2}, ... only, so d_k is uncorrelated with it
  and the cross terms vanish: S_e = S_d + |G_e L|^2 S_n / (1 - |a|^2).

RMS^2 is the sum of the spectrum over the trial's DFT bins (Parseval). Per joint:

    floor              = sqrt(|e_inf|^2 + sum S_d + sum |G_e L|^2 S_n / (1 - |a|^2))
    nonrepeating_alone = sqrt(|e_inf|^2 + sum S_d)   (a memory that learned no noise)
    amplification      = floor / nonrepeating_alone

On the finite trial both learned terms are computed as the law implements them, edges included,
and the per-bin figures kept for comparison (``repeating_per_bin``, ``learned_noise_per_bin``):
|e_inf| is the fixed point of the lifted law (``converged``; per bin it overstates the 1989 arm's
joint 2 by 24 %: its 0.9 s pole outlasts the 0.1 s final hold), and sum |G_e L|^2 S_n / (1 - |a|^2)
is its lifted series sum_j E ||G_e T^(j-1) L n||^2, T = M - L P (``learned_noise``; per bin it
misses Kavli's L = B P^-1 learning the noise at the trial's ends, tenfold on 301 samples). A
short trial can leave a mode of T at 1, where the learned noise random-walks: the floor is then
inf (no trial is at it).

S_d, S_n and e_r come from R zero-memory realisations of the scenario's noise, G_e and P from
the loop's impulse responses (``loop_response``); M and L are the law's filters as implemented.
One trial's RMS at the floor spreads from trial to trial: from the same spectra, bins taken as
independent Gaussian (``rms_spread``); a trial is at the floor when its RMS is at most the floor
plus ``AT_FLOOR_SIGMAS`` spreads, the spread the larger of that and the run's own.
"""

from __future__ import annotations

import dataclasses
from typing import Dict, Mapping, Optional, Tuple

import numpy as np

from .. import filters
from ..laws.filter_pair import FilterPairLaw
from ..trial import ILCInputError
from .converged import converged_error
from .learned_noise import learned_noise_power
from .loop_response import DEFAULT_REALISATIONS, LoopResponse, measure_loop

__all__ = ["JointFloor", "PredictedFloor", "predict_floor", "predict_from_response",
           "law_is_covered", "has_noise", "AT_FLOOR_SIGMAS"]

# a trial is at the floor when its RMS is no more than this many spreads above it
AT_FLOOR_SIGMAS = 2.0


@dataclasses.dataclass(frozen=True)
class JointFloor:
    """One joint's predicted floor, RMS in the error's unit."""

    joint: str
    predicted: float            # the floor of the law as configured
    nonrepeating_alone: float   # the floor if the memory learned no noise
    amplification: float        # predicted / nonrepeating_alone
    repeating: float            # RMS of the converged repeating part (on the finite trial)
    nonrepeating: float         # RMS of one trial's non-repeating part at a fixed memory
    learned_noise: float        # RMS the learned noise adds (G_e v~), on the finite trial
    rms_spread: float           # standard deviation of one trial's RMS at the floor
    max_contraction: float      # max |M - L P| on the DFT grid, from the loop's own P
    # the two finite-trial parts per DFT bin (circular, edges neglected), for comparison:
    repeating_per_bin: float    # converged_error_ratio times e_r
    learned_noise_per_bin: float   # |G_e L|^2 S_n / (1 - |a|^2) summed

    def to_dict(self) -> dict:
        return {key: (value if isinstance(value, str) else float(value))
                for key, value in dataclasses.asdict(self).items()}


@dataclasses.dataclass(frozen=True)
class PredictedFloor:
    """The predicted floor of every joint."""

    joints: Tuple[JointFloor, ...]
    unit: str
    realisations: int

    def floor(self) -> Dict[str, float]:
        """{joint: predicted RMS floor}; inf where the memory's noise does not settle (a mode of
        the trial-to-trial map at |T| = 1 on a short trial: the noise random-walks in it)."""
        return {entry.joint: entry.predicted for entry in self.joints}

    def detail(self) -> Dict[str, dict]:
        return {entry.joint: entry.to_dict() for entry in self.joints}

    def band(self, measured_spread: Optional[Mapping[str, float]] = None) -> Dict[str, float]:
        """{joint: the RMS a trial at the floor stays under}: the floor plus ``AT_FLOOR_SIGMAS``
        spreads, the spread the larger of the predicted one and ``measured_spread`` (the
        trial-to-trial standard deviation of the run's settled trials, when known)."""
        spread = dict(measured_spread or {})
        return {entry.joint: entry.predicted + AT_FLOOR_SIGMAS
                * max(entry.rms_spread, float(spread.get(entry.joint, 0.0)))
                for entry in self.joints}

    def at_floor(self, rms: Mapping[str, float],
                 measured_spread: Optional[Mapping[str, float]] = None) -> Dict[str, bool]:
        """{joint: the trial's RMS is within the floor's band (at it, or under it)}."""
        limits = self.band(measured_spread)
        # no finite floor (the memory's noise does not settle): no trial is at it
        return {joint: bool(np.isfinite(limit) and float(rms[joint]) <= limit)
                for joint, limit in limits.items()}

    def to_dict(self) -> dict:
        return {"unit": self.unit, "realisations": self.realisations,
                "joints": self.detail(), "at_floor_sigmas": AT_FLOOR_SIGMAS}


def law_is_covered(law) -> bool:
    """The formula covers the filter-pair laws with an LTI learning filter per joint."""
    return isinstance(law, FilterPairLaw)


def has_noise(plant) -> bool:
    """The scenario's loop has a non-repeating part: ``noise.*`` (``plant.noise``), or the older
    per-plant keys (Kavli's ``plant.noise_std``, the 1989 arm's ``plant.initial_jitter``)."""
    loop = plant.loop
    return (getattr(plant, "noise", None) is not None
            or float(getattr(loop, "noise_std", 0.0) or 0.0) > 0.0
            or float(getattr(loop, "initial_jitter", 0.0) or 0.0) > 0.0)


def _bin_weights(n_samples: int) -> np.ndarray:
    """rfft bins -> their share of the two-sided sum (DC and an even length's Nyquist once)."""
    weights = np.full(n_samples // 2 + 1, 2.0)
    weights[0] = 1.0
    if n_samples % 2 == 0:
        weights[-1] = 1.0
    return weights


@dataclasses.dataclass(frozen=True)
class PerBinFigures:
    """The circular (per DFT bin) form of the two parts the trial computes with its edges."""

    repeating: float
    learned_noise: float


def _rms_spread(weights, repeating_power, s_d, learned_bins, learned_square, floor) -> float:
    """The standard deviation of one trial's RMS at the floor: RMS^2 = sum w |X|^2, each bin
    complex Gaussian (var |X|^2 = S^2 + 2 |m|^2 S), the learned noise's per-bin shape scaled to
    its on-trial total."""
    if floor <= 0.0 or not np.isfinite(floor):
        return 0.0
    circular = float(weights @ learned_bins)
    scale = learned_square / circular if circular > 0 and np.isfinite(circular) else 0.0
    noise_power = s_d + scale * np.where(np.isfinite(learned_bins), learned_bins, 0.0)
    variance = (weights ** 2) @ (noise_power ** 2 + 2.0 * repeating_power * noise_power)
    return float(np.sqrt(variance) / (2.0 * floor))


def predict_from_response(law, response: LoopResponse, joint_names, sample_period,
                          unit: str = "rad") -> PredictedFloor:
    """The floor from a measured ``LoopResponse`` (see the module for the formula)."""
    count = response.realisations
    n_samples = response.first_error.shape[0]
    freqs = np.fft.rfftfreq(n_samples, sample_period)
    weights = _bin_weights(n_samples) / float(n_samples) ** 2   # sum w |X|^2 = mean square
    entries = []
    for column, joint in enumerate(joint_names):
        terms = law.contraction_terms(joint)
        if terms.learning_filter is None:
            raise ILCInputError(f"{law.name}: joint {joint!r} has no LTI learning filter; the "
                                "predicted floor needs one")
        memory = filters.as_filter(terms.memory_filter).frequency_response(freqs, sample_period)
        learning = filters.as_filter(terms.learning_filter).frequency_response(freqs,
                                                                               sample_period)
        g_e = np.fft.rfft(response.error_impulse[:, column])
        plant = np.fft.rfft(response.signal_impulse[:, column])
        contraction = memory - learning * plant
        modulus = np.abs(contraction)
        # per-bin power of one trial's non-repeating part, the mean over the R draws
        s_d = (np.abs(np.fft.rfft(response.error_noise[:, :, column], axis=1)) ** 2).mean(axis=0)
        s_n = (np.abs(np.fft.rfft(response.signal_noise[:, :, column], axis=1)) ** 2).mean(axis=0)
        denominator = 1.0 - memory + learning * plant
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(np.abs(denominator) > 0, np.abs((1.0 - memory) / denominator), 0.0)
            gain = np.where(modulus < 1.0, np.abs(g_e * learning) ** 2 / (1.0 - modulus ** 2),
                            np.inf)
        impulses = (response.error_impulse[:, column], response.signal_impulse[:, column])
        converged = converged_error(terms.memory_filter, terms.learning_filter, *impulses,
                                    response.first_error[:, column],
                                    response.first_signal[:, column], sample_period)
        repeating_power = np.abs(np.fft.rfft(converged)) ** 2
        first_power = np.abs(np.fft.rfft(response.first_error[:, column])) ** 2
        learned_bins = gain * s_n
        learned_square = learned_noise_power(terms.memory_filter, terms.learning_filter,
                                             *impulses, response.signal_noise[:, :, column],
                                             sample_period)
        repeating = float(np.sqrt(weights @ repeating_power))
        nonrepeating = float(np.sqrt(weights @ s_d))
        learned = float(np.sqrt(learned_square))
        alone = float(np.hypot(repeating, nonrepeating))
        floor = float(np.sqrt(alone ** 2 + learned_square))
        per_bin = PerBinFigures(float(np.sqrt(weights @ (ratio ** 2 * first_power))),
                                float(np.sqrt(weights @ learned_bins)))
        entries.append(JointFloor(joint, floor, alone, floor / alone if alone > 0 else 1.0,
                                  repeating, nonrepeating, learned,
                                  _rms_spread(weights, repeating_power, s_d, learned_bins,
                                              learned_square, floor),
                                  float(modulus.max()), per_bin.repeating, per_bin.learned_noise))
    return PredictedFloor(tuple(entries), unit, count)


def predict_floor(scenario, realisations: int = DEFAULT_REALISATIONS,
                  law=None) -> PredictedFloor:
    """The predicted floor of ``scenario``'s law (or of ``law``) on its loop and noise."""
    law = scenario.law if law is None else law
    plant = scenario.plant
    if not law_is_covered(law):
        raise ILCInputError(f"the predicted floor covers the filter-pair laws (alpha/beta, L/B), "
                            f"not {law.name!r}")
    response = measure_loop(plant.loop, plant.reference, plant.loop.injection,
                            lambda trial: law.form.signal.read(trial, law.name),
                            realisations, seed=scenario.seed)
    return predict_from_response(law, response, plant.joint_names, plant.sample_period,
                                 plant.unit)
