"""Reaching the noise floor of the repeating error, not a multiple of it (``floor.strategy``).

A fixed-gain law learns every trial's error, the part that does not repeat (sensor noise, a
disturbance that differs from trial to trial, a start pose off by a little) as well: that part
goes into the next memory, and the error stops falling at a floor above the one of the repeating
part alone. ``FloorReaching`` wraps the law as configured and, once the trial is at the floor
(``noise_floor.estimate.FloorEstimator`` of its own trials), changes how much of the law's
proposal it applies:

* ``decreasing_gain`` (stochastic-approximation ILC): v+ = v + gamma_j (T(v) - v), T the inner
  law's proposal, gamma_j = 1 / (1 + j / gain_decay_trials) over the j trials at the floor so
  far. The noise each update adds falls with gamma_j, so the memory converges to its mean
  (variance ~ 1/j) instead of wandering about it.
* ``average``: at the floor, hold the memory for ``average_trials`` (M) trials, then learn once,
  from the average of the M trials' data (every series the law reads), at that one played
  memory. The update's noise variance falls by 1/M; learning takes M trials per step.
* ``stop_at_floor``: at the floor, hold the memory (no update, the inner law not called); learn
  again when ``resume_trials`` trials in a row are above the floor's upper bound.

At the floor means: the trial's RMS is within the floor's uncertainty on every joint
(``FloorEstimate.at_floor``) and the error has stopped falling: the law's proposed change and the
one before are not positively correlated (``SETTLED_CORRELATION``; while the repeating error
still falls they point the same way, which the estimate alone cannot tell from noise), for
``confirm_trials`` trials in a row. A noise-free run never gets there (its changes decay
geometrically, each the last one scaled): the law stays as configured.

Leaving the floor: ``resume_trials`` trials in a row whose RMS is above the floor's upper bound
as estimated when it was reached (on some joint: the plant changed, a rollback). That ends the
floor mode: the law learns at its full gain again and the schedule starts afresh.

Why the inner law's certificate covers every strategy. Per joint and frequency the inner law is
v+ = M v + L s with s = s0 - P v, so T(v) - v* = a (v - v*), a = M - L P, |a| < 1 where it is
certified. Decreasing gain: v+ = v + gamma (T(v) - v), so v+ - v* = ((1 - gamma) + gamma a)
(v - v*), and for gamma in (0, 1], |(1 - gamma) + gamma a| <= (1 - gamma) + gamma |a| < 1: a
convex combination of 1 and |a| < 1 (gamma = 1 is the law as configured). Holding is v+ = v (no
step at all), and averaging is the inner law applied once at the one memory v all M trials
played: L acts linearly on the mean of s, whose repeating part is s0 - P v as for one trial,
so the map from v to v+ is T itself. Neither changes the map, so the frequency and lifted
certificates of the inner law (``contraction_terms`` delegates to it) hold for the wrapper.

The wrapper is a ``StatefulLaw``: its estimator, schedule, the running sums of ``average`` and
the inner law's own estimate (Oh-Bien-Suh's) are its ``state()``, so a learner's store resumes
them after a restart.
"""

from __future__ import annotations

import dataclasses
from typing import Dict, Mapping, Optional

import numpy as np

from ..noise_floor.estimate import FloorEstimator
from ..trial import ILCInputError, Memory, TrialData
from .base import ContractionTerms, StatefulLaw, UpdateLaw
from .floor_schedule import (SERIES, FloorAction, FloorProgress, FloorSettings, FloorStrategy,
                             memory_digest)

__all__ = ["FloorAction", "FloorProgress", "FloorReaching", "FloorSettings", "FloorStrategy",
           "SETTLED_CORRELATION", "floor_reaching", "unwrapped"]


# At the floor the proposed changes are the noise the law learns: consecutive ones are not
# positively correlated (at the fixed gain's stationary state their covariance is
# -(1 - a)/(1 + a) times the noise's, per frequency, a = M - L P); while the repeating error
# still falls they point the same way (cosine near 1). A trial is at the floor when the estimator
# says so and the cosine is at most this, on every joint.
SETTLED_CORRELATION = 0.0


def unwrapped(law: UpdateLaw) -> UpdateLaw:
    """The law as configured under any floor-reaching wrapper (for code that asks which law it
    is, e.g. the predicted floor of a filter-pair law)."""
    while isinstance(law, FloorReaching):
        law = law.inner
    return law


class FloorReaching(StatefulLaw):
    """The law ``inner``, approaching the noise floor as ``settings.strategy`` says.

    Its name, injection, parameters (plus ``floor``) and contraction terms are the inner law's:
    a store, a certificate and the reports see the law as configured.

    Parameters
    ----------
    inner : UpdateLaw
        The law as configured.
    settings : FloorSettings
        The strategy (not ``fixed_gain``: that is ``inner`` itself) and its schedule.

    Raises
    ------
    ILCInputError
        ``inner`` is not an UpdateLaw, or the strategy is fixed_gain.
    """

    def __init__(self, inner: UpdateLaw, settings: FloorSettings,
                 progress: Optional[FloorProgress] = None):
        if not isinstance(inner, UpdateLaw):
            raise ILCInputError(f"floor reaching wraps an UpdateLaw, got {type(inner).__name__}")
        if settings.strategy is FloorStrategy.FIXED_GAIN:
            raise ILCInputError("floor.strategy fixed_gain is the law as configured: no wrapper")
        self.inner = inner
        self.settings = settings
        self.name = inner.name
        self.injection = inner.injection
        self.progress = FloorProgress() if progress is None else progress

    def around(self, inner: UpdateLaw) -> "FloorReaching":
        """The same strategy around another inner law (a narrowed copy), sharing this wrapper's
        schedule, so that what the store saves of this one is what the other did."""
        return FloorReaching(inner, self.settings, self.progress)

    # ------------------------------------------------------------------ UpdateLaw
    def parameters(self) -> dict:
        return {**self.inner.parameters(), "floor": self.settings.to_dict()}

    def contraction_terms(self, joint: str) -> ContractionTerms:
        return self.inner.contraction_terms(joint)

    def check_inputs(self, trial, memory) -> None:
        self.inner.check_inputs(trial, memory)

    def gain(self, trials_at_floor: int) -> float:
        """gamma_j of decreasing_gain after j trials at the floor (1 before it)."""
        return 1.0 / (1.0 + trials_at_floor / self.settings.gain_decay_trials)

    def _next_values(self, trial: TrialData, memory: Memory):
        progress = self.progress
        self._start(trial)
        digest = memory_digest(memory.values)
        # a trial at the memory the last one played: the whole difference is non-repeating
        unchanged = np.zeros_like(trial.error) if digest == progress.last_memory else None
        progress.estimator.add_trial(trial.error, unchanged)
        progress.last_memory = digest
        estimate = progress.estimator.estimate()
        rms = np.sqrt(np.mean(trial.error ** 2, axis=0))
        within = estimate is not None and bool(np.all(estimate.within_band(rms)))
        proposal, inner_diagnostics, correlation = None, {}, None
        if progress.reached:
            # against the bound of the floor as it was reached: the estimate's own window mixes
            # the trials before a hold (other memories) with those after it
            at_floor = bool(np.all(rms <= progress.floor_bound))
            self._advance(at_floor)
        else:
            proposal, inner_diagnostics = self.inner._next_values(trial, memory)
            proposal = np.asarray(proposal, dtype=float)
            correlation = self._change_correlation(proposal - memory.values)
            at_floor = within and bool(np.all(correlation <= SETTLED_CORRELATION))
            self._advance(at_floor)
            if progress.reached:
                progress.floor_bound = (estimate.floor_rms if estimate.at_floor_rms is None
                                        else estimate.at_floor_rms).copy()
        if not progress.reached:
            if proposal is None:  # the floor was left on this trial: learn from it
                proposal, inner_diagnostics = self.inner._next_values(trial, memory)
                self._change_correlation(np.asarray(proposal, dtype=float) - memory.values)
            values, action, gain = proposal, FloorAction.LEARNED, 1.0
        else:
            progress.previous_change = None
            values, action, gain, strategy_diagnostics = self._strategy_step(trial, memory,
                                                                             digest, proposal)
            inner_diagnostics = dict(inner_diagnostics, **strategy_diagnostics)
        diagnostics = dict(inner_diagnostics)
        diagnostics.update({
            "floor_strategy": self.settings.strategy.value, "floor_action": action.value,
            "at_floor": at_floor, "within_floor": within, "floor_reached": progress.reached,
            "floor_gain": gain, "trials_at_floor": progress.trials_at_floor,
            "change_correlation": (None if correlation is None
                                   else dict(zip(trial.joint_names, correlation.tolist()))),
            "floor_rms": None if estimate is None else dict(zip(trial.joint_names,
                                                                estimate.floor_rms.tolist()))})
        return values, diagnostics

    def _change_correlation(self, change: np.ndarray) -> np.ndarray:
        """(n_joints,) cosine of this proposed change with the one before (1 before there is
        one); keeps this change for the next trial."""
        previous, self.progress.previous_change = self.progress.previous_change, change
        if previous is None or previous.shape != change.shape:
            return np.ones(change.shape[1])
        product = np.einsum("ij,ij->j", change, previous)
        norms = np.sqrt(np.einsum("ij,ij->j", change, change)
                        * np.einsum("ij,ij->j", previous, previous))
        # no change at all (a law at a noise-free fixed point) proposes nothing: settled
        return np.where(norms > 0.0, product / np.where(norms > 0.0, norms, 1.0), -1.0)

    def _start(self, trial: TrialData) -> None:
        progress = self.progress
        names = tuple(trial.joint_names)
        if progress.estimator is None:
            progress.estimator = FloorEstimator(names, trial.sample_period,
                                                settle_trials=self.settings.settle_trials,
                                                window=self.settings.window)
            progress.joint_names, progress.sample_period = names, float(trial.sample_period)
        elif names != progress.joint_names:
            raise ILCInputError(f"{self.name} ({self.settings.strategy.value}): the floor "
                                f"estimate is of joints {list(progress.joint_names)}, the trial "
                                f"has {list(names)}")

    def _advance(self, at_floor: bool) -> None:
        progress = self.progress
        if not progress.reached:
            progress.confirmations = progress.confirmations + 1 if at_floor else 0
            if progress.confirmations >= self.settings.confirm_trials:
                progress.reached, progress.trials_above = True, 0
            return
        progress.trials_above = 0 if at_floor else progress.trials_above + 1
        if progress.trials_above >= self.settings.resume_trials:
            progress.leave_floor()

    def _strategy_step(self, trial: TrialData, memory: Memory, digest: str,
                       proposal: Optional[np.ndarray]):
        """(values, action, gain, diagnostics) at the floor; ``proposal``: the inner law's, when
        it was computed on this trial already (the trial that reached the floor)."""
        progress, strategy = self.progress, self.settings.strategy
        if strategy is FloorStrategy.STOP_AT_FLOOR:
            return memory.values.copy(), FloorAction.HELD, 0.0, {}
        progress.trials_at_floor += 1
        if strategy is FloorStrategy.DECREASING_GAIN:
            gain = self.gain(progress.trials_at_floor)
            diagnostics = {}
            if proposal is None:
                proposal, diagnostics = self.inner._next_values(trial, memory)
            values = memory.values + gain * (np.asarray(proposal, dtype=float) - memory.values)
            return values, FloorAction.SCALED, gain, diagnostics
        # average: the running sums hold trials played at this one memory only
        if progress.average_memory != digest:
            progress.clear_average()
            progress.average_memory = digest
        for name in SERIES:
            series = getattr(trial, name)
            if series is None:
                progress.average_sums.pop(name, None)  # averaged only where every trial has it
            elif progress.average_count == 0:
                progress.average_sums[name] = np.array(series, dtype=float)
            elif name in progress.average_sums:
                progress.average_sums[name] = progress.average_sums[name] + series
        progress.average_count += 1
        if progress.average_count < self.settings.average_trials:
            return memory.values.copy(), FloorAction.HELD, 0.0, {
                "averaged_trials": progress.average_count}
        count = progress.average_count
        averaged = dataclasses.replace(trial, **{
            name: (progress.average_sums[name] / count if name in progress.average_sums
                   else None) for name in SERIES})
        progress.clear_average()
        values, diagnostics = self.inner._next_values(averaged, memory)
        return values, FloorAction.AVERAGED, 1.0, dict(diagnostics, averaged_trials=count)

    # ------------------------------------------------------------------ StatefulLaw
    def state(self) -> Dict[str, np.ndarray]:
        """The strategy, schedule, running sums, estimator and the inner law's estimate."""
        arrays = {"floor.strategy": np.array(self.settings.strategy.value),
                  **self.progress.to_arrays()}
        if isinstance(self.inner, StatefulLaw):
            arrays.update({f"inner.{key}": np.asarray(value)
                           for key, value in self.inner.state().items()})
        return arrays

    def load_state(self, arrays: Mapping[str, np.ndarray]) -> None:
        """Continue from ``state()``'s arrays. The state of another strategy keeps its estimator
        and the inner law's estimate, the schedule starts afresh; the state of the bare inner law
        (a store learned with fixed_gain) is the inner law's."""
        self.reset()
        if "floor.strategy" not in arrays:
            if isinstance(self.inner, StatefulLaw):
                self.inner.load_state(arrays)
            return
        same = str(arrays["floor.strategy"]) == self.settings.strategy.value
        self.progress.load_arrays(arrays, self.settings, schedule=same)
        inner = {key[len("inner."):]: value for key, value in arrays.items()
                 if key.startswith("inner.")}
        if inner and isinstance(self.inner, StatefulLaw):
            self.inner.load_state(inner)

    def reset(self) -> None:
        """Forget the estimate, the schedule and the inner law's estimate (in place: a wrapper
        sharing the schedule forgets it too)."""
        self.progress.forget()
        if isinstance(self.inner, StatefulLaw):
            self.inner.reset()


def floor_reaching(inner: UpdateLaw, settings: FloorSettings) -> UpdateLaw:
    """``inner`` approaching the floor as ``settings`` says: the law itself for fixed_gain (bit for
    bit as configured), else a ``FloorReaching`` around it."""
    if settings.strategy is FloorStrategy.FIXED_GAIN:
        return inner
    return FloorReaching(inner, settings)
