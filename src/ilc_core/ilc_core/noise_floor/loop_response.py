"""What the predicted floor needs from a loop, measured by running it at a fixed memory.

Three kinds of trial, none learning, all on the scenario's reference:

* the repeating part: one trial of the loop's noise-free twin (``noise.*``, Kavli's
  ``noise_std`` and the reset jitter off) at the zero memory: e_r and s_r, the first trial's
  repeating error and learned signal;
* the non-repeating part: R trials of the loop with its noise at the zero memory, each its own
  realisation (trial indices ``REALISATION_BASE + r``, far from a run's own); each minus the
  noise-free trial is one exact draw of d and n (the loop is linear). The quantisation of
  ``noise.position_resolution`` / ``velocity_resolution`` is drawn as what the linear model takes
  it to be, white noise of variance step^2 / 12 added to the sensor noise (Widrow's model, good
  when the sensor noise dithers it, as one count of noise does): the quantised loop runs step by
  step in Python (seconds per 1989 trial), the linear one in C, so R realisations cost less than
  one quantised trial;
* the loop's response to the memory: per joint, a noise-free trial whose memory is an impulse on
  that joint at sample 0, minus the noise-free trial: h_e (error) and h_s (learned signal), so
  G_e and P are the loop's own (the true arm of a perturbed scenario, the sampled PD, Kavli's
  simulated AR model), on the trial's own DFT grid. Why not the certificate's model: it gives P
  but not G_e for De Luca-Paesano-Ulivi (the learned signal is the feedback effort, not the
  error), and only a set of models for Kavli. The impulse is scaled so the error's response peaks
  at ``IMPULSE_PEAK_FRACTION`` of the reference's range; a loop that saturates on it is refused.
"""

from __future__ import annotations

import copy
import dataclasses
from typing import Callable, Tuple

import numpy as np

from ..simulation import simulate_trial_record
from ..trial import ILCInputError, Memory, TrialData

REALISATION_BASE = 1_000_000
DEFAULT_REALISATIONS = 16
IMPULSE_PEAK_FRACTION = 0.01


@dataclasses.dataclass(frozen=True)
class LoopResponse:
    """Per joint (the last axis), on the trial's samples."""

    first_error: np.ndarray     # (n_samples, n_joints) e_r, noise-free at the zero memory
    first_signal: np.ndarray    # (n_samples, n_joints) s_r
    error_noise: np.ndarray     # (R, n_samples, n_joints) draws of d
    signal_noise: np.ndarray    # (R, n_samples, n_joints) draws of n
    error_impulse: np.ndarray   # (n_samples, n_joints) h_e: e responds to v as -h_e * v
    signal_impulse: np.ndarray  # (n_samples, n_joints) h_s: s responds to v as -h_s * v

    @property
    def realisations(self) -> int:
        return self.error_noise.shape[0]


def noise_free(loop):
    """A copy of ``loop`` without its non-repeating parts (its quantisation as an arm parameter,
    ``plant.quantisation``, stays: it repeats)."""
    twin = copy.copy(loop)
    for name, off in (("noise", None), ("noise_std", 0.0), ("initial_jitter", 0.0)):
        if hasattr(twin, name):
            setattr(twin, name, off)
    return twin


def linearised(loop):
    """A copy of ``loop`` whose ``noise.*`` quantisation is additive white noise of variance
    step^2 / 12 on the sensor noise (the loop unchanged when it quantises nothing)."""
    spec = getattr(loop, "noise", None)
    if spec is None or not getattr(spec, "quantised", False):
        return loop
    n = len(loop.joint_names)
    position = np.hypot(spec.per_joint("position_std", n), spec.position_resolution / 12 ** 0.5)
    velocity = np.hypot(spec.per_joint("velocity_std", n), spec.velocity_resolution / 12 ** 0.5)
    twin = copy.copy(loop)
    twin.noise = dataclasses.replace(spec, position_std=tuple(position.tolist()),
                                     velocity_std=tuple(velocity.tolist()),
                                     position_resolution=0.0, velocity_resolution=0.0)
    return twin


def _run(loop, reference, memory: Memory, trial_index: int, seed) -> Tuple[TrialData, bool]:
    record = simulate_trial_record(loop, reference, memory, seed=seed, trial_index=trial_index)
    saturated = record.saturated is not None and bool(np.any(record.saturated))
    return record.trial, saturated


def _impulse_responses(loop, reference, injection, read_signal, first: TrialData, seed):
    names, period, n_samples = reference.joint_names, reference.sample_period, reference.n_samples
    first_signal = np.asarray(read_signal(first), dtype=float)
    span = float(np.ptp(reference.position, axis=0).max()) or 1.0
    target = IMPULSE_PEAK_FRACTION * span
    error_impulse = np.empty((n_samples, len(names)))
    signal_impulse = np.empty((n_samples, len(names)))
    for column, joint in enumerate(names):
        amplitude = 1.0
        for attempt in range(4):  # scaled until the response peaks near the target
            values = np.zeros((n_samples, len(names)))
            values[0, column] = amplitude
            pulsed = Memory(names, period, values, trial_index=1, injection=injection)
            trial, saturated = _run(loop, reference, pulsed, REALISATION_BASE, seed)
            if saturated:
                raise ILCInputError(f"joint {joint!r}: the loop saturates on a memory impulse of "
                                    f"{amplitude:.3g}; the predicted floor needs a linear loop")
            change = first.error[:, column] - trial.error[:, column]
            peak = float(np.abs(change).max())
            if peak > 0.0 and 0.5 * target <= peak <= 2.0 * target:
                break
            amplitude *= (target / peak) if peak > 0.0 else 1e3
        error_impulse[:, column] = change / amplitude
        pulsed_signal = np.asarray(read_signal(trial), dtype=float)[:, column]
        signal_impulse[:, column] = (first_signal[:, column] - pulsed_signal) / amplitude
    return error_impulse, signal_impulse


def measure_loop(loop, reference, injection: str, read_signal: Callable[[TrialData], np.ndarray],
                 realisations: int = DEFAULT_REALISATIONS, seed: int = 0) -> LoopResponse:
    """The repeating part, R draws of the non-repeating part and the impulse responses of
    ``loop`` (see the module).

    ``read_signal(trial)`` is what the law's learning filter reads of a trial (the feedback effort
    for De Luca-Paesano-Ulivi, the error for Kavli); ``seed`` seeds the loop's older random
    effects (as ``run_learning`` does, ``seed + trial``).
    """
    if realisations < 1:
        raise ILCInputError(f"the floor needs at least 1 realisation, got {realisations}")
    names, period, n_samples = reference.joint_names, reference.sample_period, reference.n_samples
    zero = Memory.zeros(names, period, n_samples, injection=injection, trial_index=1)
    quiet = noise_free(loop)
    first, _ = _run(quiet, reference, zero, REALISATION_BASE, seed)
    first_signal = np.asarray(read_signal(first), dtype=float)
    noisy = linearised(loop)
    error_noise, signal_noise = [], []
    for r in range(realisations):
        index = REALISATION_BASE + r
        trial, _ = _run(noisy, reference, zero, index, seed + index)
        error_noise.append(trial.error - first.error)
        signal_noise.append(np.asarray(read_signal(trial), dtype=float) - first_signal)
    error_impulse, signal_impulse = _impulse_responses(quiet, reference, injection, read_signal,
                                                       first, seed)
    return LoopResponse(first.error, first_signal, np.stack(error_noise), np.stack(signal_noise),
                        error_impulse, signal_impulse)
