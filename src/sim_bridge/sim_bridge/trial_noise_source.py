"""The simulated arm's non-repeating part (the ``noise.*`` keys): which trial the arm is in, and
that trial's realisation of ``ilc_formats.trial_noise``, the one the engine draws too.

A trial starts at a reset (``ArmSimulator.reset``: ~/reset, the direct hardware port's reset,
whatever route commands the arm): the n-th reset after the simulator was built starts trial
``first_trial + n - 1`` (``trial.first_index``, the controller's first trial index; ``ilc run``
gives it, also when it resumes a run), unless the caller names the trial. The state before the
first reset belongs to trial ``first_trial - 1``. Trial k's realisation is
``NoiseSpec.for_trial(k, joint_names)``:

* its start offset is added to the reset's target positions (the repositioned start is off by a
  little);
* its disturbance torque, evaluated at each physics step's time since the reset, is added to the
  motor effort before the joint torques are summed (so the implicit damping and the effort limit
  of the command are as without it; the published effort stays the command);
* its measurement (white noise, then quantisation) turns every sampled true state into what is
  published and what the direct port hands its controller, one row per sample in order: the
  reset's state, then one per control step.

Every route (joint_states, ~/reset's answer, the direct port, forward_command_controller,
realtime, the trajectory servo) reads the same measured sample, so they all see the same noise.
Unlike ``disturbances.measurement_noise``, re-seeded with the same seed at every reset (so its
noise repeats from trial to trial and can be learned), this realisation differs in every trial
and is reproducible from (noise.seed, trial index).
"""

from __future__ import annotations

from typing import Dict, Optional, Sequence, Tuple

import numpy as np

from ilc_formats.errors import ILCInputError
from ilc_formats.trial_noise import NoiseSpec, TrialNoise

from .errors import SimulatorInputError

# physics steps whose disturbance is evaluated at once (one matrix product instead of one per step)
DISTURBANCE_BLOCK = 1024


class TrialNoiseSource:
    """The current trial's noise of one simulator; inert (``enabled`` false) for a spec that is
    all zero, so the arm behaves exactly as without it."""

    def __init__(self, spec: NoiseSpec, joint_names: Sequence[str], first_trial: int,
                 control_period: float, substeps: int, physics_step: float):
        if isinstance(first_trial, bool) or int(first_trial) != first_trial or first_trial < 1:
            raise SimulatorInputError(f"trial.first_index must be a whole number >= 1, got "
                                      f"{first_trial!r}")
        self.spec = spec
        self.enabled = spec.enabled
        self.measures = spec.sensor_noise or spec.quantised
        self.disturbs = spec.disturbed
        self.joint_names = tuple(joint_names)
        self.first_trial = int(first_trial)
        self._control_period, self._substeps = float(control_period), int(substeps)
        self._physics_step = float(physics_step)
        self.trial: Optional[TrialNoise] = None
        self.trial_index = self.first_trial - 2   # the build's own reset makes it first - 1
        self._block_start = -1
        self._block = np.zeros((0, len(self.joint_names)))
        if self.enabled:
            try:  # per-joint lengths against the robot, refused at start-up, not at a reset
                spec.for_trial(0, self.joint_names)
            except ILCInputError as error:
                raise SimulatorInputError(f"{error} (joints {list(self.joint_names)})") from None

    def begin(self, trial_index: Optional[int] = None) -> None:
        """A reset: trial ``trial_index``, or the one after the current."""
        index = self.trial_index + 1 if trial_index is None else trial_index
        if isinstance(index, bool) or int(index) != index or index < 0:
            raise SimulatorInputError(f"trial index must be a whole number >= 0, got {index!r}")
        self.trial_index = int(index)
        self._block_start = -1
        self.trial = (self.spec.for_trial(self.trial_index, self.joint_names) if self.enabled
                      else None)

    def start_offsets(self) -> Dict[str, float]:
        """rad by joint name, added to the reset's target ({} without a start error)."""
        if self.trial is None or not any(self.spec.start_std):
            return {}
        return dict(zip(self.joint_names, self.trial.start_offset.tolist()))

    def disturbance(self, step_count: int, substep: int) -> Optional[np.ndarray]:
        """N m per published joint over the physics step ``substep`` of control step
        ``step_count`` since the reset; None without a disturbance."""
        if self.trial is None or not self.disturbs:
            return None
        index = step_count * self._substeps + substep
        offset = index - self._block_start
        if self._block_start < 0 or not 0 <= offset < len(self._block):
            self._block_start, offset = index, 0
            steps = np.arange(index, index + DISTURBANCE_BLOCK)
            # the times the physics step passes: control steps times the period, plus substeps
            times = (steps // self._substeps) * self._control_period \
                + (steps % self._substeps) * self._physics_step
            self._block = self.trial.disturbance(times)
        return self._block[offset]

    def measure(self, positions: np.ndarray, velocities: np.ndarray
                ) -> Tuple[np.ndarray, np.ndarray]:
        """What the sensors read of one true sample (published order): this trial's next row."""
        if self.trial is None or not self.measures:
            return positions, velocities
        return self.trial.measure(positions, velocities)


def describe(source: TrialNoiseSource) -> str:
    """The start-up line of a simulator whose arm is noisy."""
    spec = source.spec
    parts = [f"{name} {list(getattr(spec, name))}" for name in
             ("position_std", "velocity_std", "disturbance_std", "start_std")
             if any(getattr(spec, name))]
    parts += [f"{name} {getattr(spec, name):g}" for name in
              ("position_resolution", "velocity_resolution") if getattr(spec, name)]
    if spec.disturbed:
        parts.append(f"disturbance_band_hz {list(spec.disturbance_band_hz)}")
    return (f"noise.* on (a new realisation every trial, seed {spec.seed}; the n-th reset starts "
            f"trial {source.first_trial} + n - 1): {', '.join(parts)}")
