"""The identification excitation from parameters: the ``excitation.*`` keys the controller also
reads.

    excitation.kind       none (default) | multisine
    excitation.trials     trial indices that carry it; empty or absent: every trial
    excitation.amplitude  peak per joint (or one for all) in the memory's unit; 0 or absent: the
                          safe default, 2 % of controller.effort_limit (effort memories) or that
                          effort over the P gain (position-reference memories)
    excitation.band_hz    [low, high], default [0.5, 20]
    excitation.period     s, default 2 (lines every 1 / period Hz)
    excitation.seed       default 1
    excitation.ramp       s of fade in and out, default 0.25
"""

from __future__ import annotations

from typing import Optional

from ilc_core.identification.excitation import (EFFORT_FRACTION, Excitation, ExcitationKind,
                                                ExcitationSchedule, safe_amplitude)
from ilc_core.trial import ILCInputError
from ilc_formats.parameter_files import ParameterError, Parameters


def _safe_amplitude(parameters: Parameters, n_joints: int, injection: str) -> tuple:
    controller = parameters.section("controller")
    limit = (controller.per_joint("effort_limit", n_joints) if controller.has("effort_limit")
             else None)
    kp = controller.per_joint("kp", n_joints) if controller.has("kp") else None
    return safe_amplitude(injection, limit, kp, n_joints)


def excitation_schedule(parameters: Parameters, joint_names, injection: str,
                        sample_period: float) -> Optional[ExcitationSchedule]:
    """The scenario's excitation, or None when ``excitation.kind`` is none; a band or a period the
    trial's sampling cannot play is refused now, as the controller refuses it."""
    section = parameters.section("excitation")
    kind = ExcitationKind(section.string("kind", "none",
                                         choices=[kind.value for kind in ExcitationKind]))
    if kind is ExcitationKind.NONE:
        return None
    n = len(joint_names)
    amplitude = tuple(section.per_joint("amplitude", n, 0.0))
    trials = section.raw("trials", [])
    if not isinstance(trials, list) or any(isinstance(k, bool) or not isinstance(k, int) or k < 1
                                           for k in trials):
        raise ParameterError(f"{parameters.source}: excitation.trials must be a list of trial "
                             f"indices >= 1, got {trials!r}")
    band = section.numbers("band_hz", [0.5, 20.0], length=2)
    try:
        if not any(amplitude):
            amplitude = _safe_amplitude(parameters, n, injection)
        excitation = Excitation(kind, amplitude, (band[0], band[1]), section.number("period", 2.0),
                                section.integer("seed", 1, minimum=0),
                                section.number("ramp", 0.25, minimum=0.0))
        excitation.check_sampling(sample_period)
    except ILCInputError as error:
        raise ParameterError(f"{parameters.source}: {error}") from None
    return ExcitationSchedule(excitation, tuple(trials))


__all__ = ["EFFORT_FRACTION", "excitation_schedule"]
