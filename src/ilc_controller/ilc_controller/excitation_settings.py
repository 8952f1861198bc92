"""The identification trial: which trials add a seeded multisine to the memory they play, and how
large it is (the ``excitation.*`` parameters, the scenario files' keys). No rclpy.

The excitation itself is ``ilc_core.identification.excitation.Excitation``: the bag of a trial that
carries it records ``Excitation.to_json()`` (custom data ``ilc.excitation``), from which the
analysis and the learner regenerate it exactly. Its amplitude is in the memory's unit; when it
is not given (0.0) it is derived from the effort limit, so that a first identification trial
needs no guess: 2 % of ``controller.effort_limit`` for an effort memory, and for a reference
memory the offset whose P action is that effort (2 % of the limit / controller.kp).
"""

from __future__ import annotations

from typing import Any, Mapping, Optional, Sequence, Tuple

from ilc_core.identification.excitation import (Excitation, ExcitationKind, ExcitationSchedule,
                                                safe_amplitude)
from ilc_core.trial import INJECTION_EFFORT, ILCInputError
from ilc_formats.parameter_files import ParameterError

# ``excitation.trials: [0]``: every trial. ROS types a parameter by its value and an empty list
# has no element type (rclpy declares [] as a byte array, and a file's [] as "not set"), so
# "every trial" is the one index no trial has (trials count from 1).
EVERY_TRIAL = 0


def trial_indices(value: Sequence[int], source: str) -> Tuple[int, ...]:
    """``excitation.trials`` as the schedule's indices: () for every trial ([0] or [])."""
    indices = tuple(int(k) for k in value)
    if EVERY_TRIAL in indices and len(indices) > 1:
        raise ParameterError(f"{source}: parameter 'excitation.trials' is {list(indices)}: "
                             f"[{EVERY_TRIAL}] means "
                             "every trial; give either [0] or the trial indices (>= 1)")
    return () if indices in ((), (EVERY_TRIAL,)) else tuple(sorted(set(indices)))


def _per_joint(value, n: int, source: str) -> Tuple[float, ...]:
    values = ([float(value)] * n if isinstance(value, (int, float))
              else [float(item) for item in value])
    if len(values) != n:
        raise ParameterError(f"{source}: parameter 'excitation.amplitude' needs one value, or one "
                             f"per joint ({n}), "
                             f"got {len(values)}")
    return tuple(values)


def excitation_schedule(values: Mapping[str, Any], injection: str, sample_period: float,
                        kp: Sequence[float],
                        effort_limit: Optional[Sequence[float]], source: str = "parameters"
                        ) -> Optional[ExcitationSchedule]:
    """The trials' excitation from the checked ``excitation.*`` values, or None when the kind is
    none. Band, period and trials are checked whatever the kind, so that switching it on at run
    time cannot meet a value found wrong only then."""
    n = len(kp)
    kind = ExcitationKind(values.get("excitation.kind", ExcitationKind.NONE.value))
    trials = trial_indices(values.get("excitation.trials", ()), source)
    band = list(values.get("excitation.band_hz", (0.5, 20.0)))
    if len(band) != 2:
        raise ParameterError(f"{source}: parameter 'excitation.band_hz' must be [low, high] Hz, "
                             f"got {band}")
    given = _per_joint(values.get("excitation.amplitude", 0.0), n, source)
    try:
        shape = Excitation(ExcitationKind.MULTISINE, (1.0,) * n, (band[0], band[1]),
                           float(values.get("excitation.period", 2.0)),
                           int(values.get("excitation.seed", 1)),
                           float(values.get("excitation.ramp", 0.25)))
    except ILCInputError as error:
        raise ParameterError(f"{source}: excitation: {error}") from None
    try:
        shape.check_sampling(sample_period)
        if kind is ExcitationKind.NONE:
            return None
        amplitude = given if any(given) else safe_amplitude(injection, effort_limit, kp, n)
    except ILCInputError as error:
        raise ParameterError(f"{source}: {error}") from None
    return ExcitationSchedule(Excitation(kind, amplitude, shape.band_hz, shape.period, shape.seed,
                                         shape.ramp),
                              trials)


def excitation_of_trial(schedule: Optional[ExcitationSchedule],
                        trial_index: int) -> Optional[Excitation]:
    """The excitation trial ``trial_index`` carries, or None."""
    if schedule is None or not schedule.applies_to(trial_index):
        return None
    return schedule.excitation


def trials_in_force(schedule_trials: Tuple[int, ...]) -> list:
    """``excitation.trials`` as ``ros2 param get`` shows it: the indices, or [0] for every
    trial."""
    return list(schedule_trials) or [EVERY_TRIAL]


def describe(excitation: Excitation, injection: str) -> str:
    """A log line for a trial that carries ``excitation``."""
    unit = "N m" if injection == INJECTION_EFFORT else "rad"
    low, high = excitation.band_hz
    return (f"identification excitation: {excitation.kind.value} added to the memory, peak "
            f"{[float(f'{peak:.4g}') for peak in excitation.amplitude]} {unit}, "
            f"band [{low:g}, {high:g}] Hz, period "
            f"{excitation.period:g} s, seed {excitation.seed}")
