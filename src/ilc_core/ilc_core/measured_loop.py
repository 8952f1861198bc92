"""The non-repeating parts of a trial as the engine's loops apply them (``noise.*``).

What a robot logs is what its sensors read: the loops of :mod:`ilc_core.simulation` record the
measured position and velocity (noise added, then quantised), the PD acts on those, the
disturbance torque adds to the effort at the joint (after any effort limit: it is not commanded,
so ``command`` does not hold it), and the start offset adds to the repositioned start. The
realisation of trial k is ``NoiseSpec.for_trial(k, joint_names)`` (ilc_formats.trial_noise), the
same one the PyBullet simulator draws from the same keys.

The disturbance is sampled at the control instants k T and held over the period in the 1989 loop
(the DSP's zero-order hold: the band ends at a few Hz, 1e-3 of the 2.5 kHz rate), and interpolated
like the feedforward in TorqueLoop.
"""

from __future__ import annotations

from typing import Optional, Sequence, Tuple

import numpy as np

from ilc_formats.trial_noise import NoiseSpec, TrialNoise
from .trial import ILCInputError

__all__ = ["active_noise", "refuse_both", "disturbance_samples", "sensor_noise_input",
           "trial_noise_for"]


def active_noise(noise: Optional[NoiseSpec]) -> Optional[NoiseSpec]:
    """``noise`` when it does anything, else None (so a loop without it runs exactly as before)."""
    if noise is None:
        return None
    if not isinstance(noise, NoiseSpec):
        raise ILCInputError(f"noise must be an ilc_formats.trial_noise.NoiseSpec or None, got "
                            f"{type(noise).__name__}")
    return noise if noise.enabled else None


def refuse_both(old_name: str, old_value, noise: Optional[NoiseSpec], new_name: str) -> None:
    """An older key and its ``noise.*`` counterpart describe the same effect twice: refused."""
    if noise is not None and old_value and any(np.atleast_1d(getattr(noise, new_name))):
        raise ILCInputError(f"{old_name} and noise.{new_name} both given: they are the same "
                            f"effect; give noise.{new_name} only")


def trial_noise_for(noise: Optional[NoiseSpec], trial_index: Optional[int],
                    joint_names: Sequence[str]) -> Optional[TrialNoise]:
    """The trial's realisation (trial index None counts as 0), None without noise."""
    if noise is None:
        return None
    return noise.for_trial(0 if trial_index is None else int(trial_index), joint_names)


def disturbance_samples(trial_noise: TrialNoise, n_samples: int, period: float) -> np.ndarray:
    """The disturbance torque at the n_samples + 1 instants k T of a trial and its held step,
    (n_samples + 1, n_joints)."""
    return trial_noise.disturbance(np.arange(n_samples + 1) * period)


def sensor_noise_input(trial_noise: TrialNoise, kp: np.ndarray, kd: np.ndarray,
                       n_samples: int) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The trial's sensor noise (position, velocity), (n_samples, n_joints) each, drawn as the
    stepwise loop draws it (one row per sample), and the effort the PD makes of it,
    -(kp n_q + kd n_v): the PD acts on q + n_q, so the noise enters a linear loop as that input."""
    position_noise, velocity_noise = trial_noise.draw_sensor_noise(n_samples)
    return position_noise, velocity_noise, -(kp * position_noise + kd * velocity_noise)
