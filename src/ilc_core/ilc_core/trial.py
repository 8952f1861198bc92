"""Trial data and learned memories: the values every update law takes and returns.

All series are arrays of shape (n_samples, n_joints) sampled at a fixed period,
sample n at time n * sample_period from the start of the trial. Joint order is
the order of ``joint_names``; anything that crosses a process boundary (bags,
messages) is re-ordered by name before it gets here, so the core can rely on
positions.
"""

from __future__ import annotations

import dataclasses
import numbers
import types
from typing import Iterable, Mapping, Optional, Sequence, Tuple

import numpy as np

from ilc_formats import errors

INJECTION_EFFORT = "effort"
INJECTION_POSITION_REFERENCE = "position_reference"
INJECTIONS = (INJECTION_EFFORT, INJECTION_POSITION_REFERENCE)


ILCInputError = errors.ILCInputError  # re-exported: the engine's modules raise it from here


def as_series(name: str, values, n_joints: Optional[int] = None,
              n_samples: Optional[int] = None) -> np.ndarray:
    """Return ``values`` as a finite float array of shape (n_samples, n_joints).

    Parameters
    ----------
    name : str
        What the series is, named in errors.
    values : array_like, shape (n_samples,) or (n_samples, n_joints)
        A 1-D array is taken as one joint.
    n_joints, n_samples : int, optional
        The shape required, if any.

    Returns
    -------
    numpy.ndarray, shape (n_samples, n_joints)

    Raises
    ------
    ILCInputError
        The shape is wrong, the series is empty, or a value is NaN or infinite (its sample and
        joint column named).
    """
    array = np.asarray(values, dtype=float)
    if array.ndim == 1:
        array = array[:, None]
    if array.ndim != 2:
        raise ILCInputError(
            f"{name}: expected an array of shape (n_samples, n_joints), got shape {array.shape}")
    if n_joints is not None and array.shape[1] != n_joints:
        raise ILCInputError(
            f"{name}: has {array.shape[1]} joint column(s), expected {n_joints}")
    if n_samples is not None and array.shape[0] != n_samples:
        raise ILCInputError(
            f"{name}: has {array.shape[0]} samples, expected {n_samples}")
    if array.shape[0] == 0:
        raise ILCInputError(f"{name}: is empty")
    if not np.all(np.isfinite(array)):
        bad = np.argwhere(~np.isfinite(array))[0]
        raise ILCInputError(
            f"{name}: non-finite value {array[tuple(bad)]!r} at sample {bad[0]}, joint column "
            f"{bad[1]}")
    return array


def check_sample_period(sample_period, name: str = "sample_period") -> float:
    """``sample_period`` as a positive finite float (s); ILCInputError naming ``name`` if not."""
    try:
        period = float(sample_period)
    except (TypeError, ValueError):
        raise ILCInputError(f"{name} must be a positive number of seconds, got "
                            f"{sample_period!r}") from None
    if not np.isfinite(period) or period <= 0.0:
        raise ILCInputError(f"{name} must be a positive number of seconds, got {sample_period!r}")
    return period


def check_joint_names(joint_names: Sequence[str]) -> tuple:
    """The names as a tuple of str; ILCInputError if there are none or one is repeated."""
    names = tuple(str(name) for name in joint_names)
    if not names:
        raise ILCInputError("joint_names is empty")
    if len(set(names)) != len(names):
        raise ILCInputError(f"joint_names has duplicates: {list(names)}")
    return names


class SampledSeries:
    """What every value on a trial's time grid has: joints, a sample period, samples."""

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    @property
    def time(self) -> np.ndarray:
        """Seconds from the start of the trial, sample n at n * sample_period."""
        return np.arange(self.n_samples) * self.sample_period


@dataclasses.dataclass(frozen=True)
class TrialData(SampledSeries):
    """One recorded trial, aligned on the reference's time grid.

    ``feedback_effort`` is u', the feedback controller's own output (None where
    the servo is a closed box, as in Kavli's robot); ``feedforward`` is the
    learned signal that was actually applied during the trial (v_k), in the
    place named by ``injection``. Optional series are None when not recorded;
    a law that needs one raises ILCInputError naming it (see ``require``). ``error`` is the
    tracking error the learner works on: reference - position (for an elastic-joint arm: link
    positions). Every series is checked and stored as (n_samples, n_joints).

    Parameters
    ----------
    joint_names : sequence of str
        The columns' joints, distinct.
    sample_period : float
        s.
    reference, position, feedforward : array_like, shape (n_samples, n_joints)
        Position reference, measured position, and the feedforward v_k applied.
    feedback_effort, velocity, reference_velocity : array_like, optional
        Recorded when available, the same shape.
    reference_acceleration, acceleration, command : array_like, optional
        Likewise (``command``: the total effort).
    trial_index : int, optional
        k (default 0).
    injection : str, optional
        Where ``feedforward`` was played, one of ``INJECTIONS`` (default 'effort').

    Raises
    ------
    ILCInputError
        Duplicate joints, a bad period or injection, or a series of the wrong shape or not
        finite.
    """

    joint_names: tuple
    sample_period: float
    reference: np.ndarray
    position: np.ndarray
    feedforward: np.ndarray
    feedback_effort: Optional[np.ndarray] = None
    velocity: Optional[np.ndarray] = None
    reference_velocity: Optional[np.ndarray] = None
    reference_acceleration: Optional[np.ndarray] = None
    acceleration: Optional[np.ndarray] = None
    command: Optional[np.ndarray] = None
    trial_index: int = 0
    injection: str = INJECTION_EFFORT

    def __post_init__(self):
        names = check_joint_names(self.joint_names)
        object.__setattr__(self, "joint_names", names)
        object.__setattr__(self, "sample_period", check_sample_period(self.sample_period))
        if self.injection not in INJECTIONS:
            raise ILCInputError(f"injection must be one of {INJECTIONS}, got {self.injection!r}")
        n_joints = len(names)
        reference = as_series("reference", self.reference, n_joints)
        n_samples = reference.shape[0]
        object.__setattr__(self, "reference", reference)
        for field in ("position", "feedforward"):
            object.__setattr__(self, field,
                               as_series(field, getattr(self, field), n_joints, n_samples))
        for field in ("feedback_effort", "velocity", "reference_velocity",
                      "reference_acceleration", "acceleration", "command"):
            value = getattr(self, field)
            if value is not None:
                object.__setattr__(self, field, as_series(field, value, n_joints, n_samples))

    @property
    def n_samples(self) -> int:
        """Samples of the trial."""
        return self.reference.shape[0]

    def require(self, field: str, law: str) -> np.ndarray:
        """Series ``field``, recorded.

    Parameters
    ----------
    field : str
        A TrialData series name.
    law : str
        Who needs it, named in the error.

    Returns
    -------
    numpy.ndarray, shape (n_samples, n_joints)

    Raises
    ------
    ILCInputError
        The series was not recorded.
    """
        value = getattr(self, field)
        if value is None:
            raise ILCInputError(f"{law} needs the trial's {field}, which was not recorded")
        return value

    @property
    def error(self) -> np.ndarray:
        """Tracking error reference - position, (n_samples, n_joints)."""
        return self.reference - self.position

    def error_norms(self) -> dict:
        """Per joint RMS and max-abs tracking error.

    Returns
    -------
    dict
        {'rms': {joint: float}, 'max_abs': {joint: float}}.
    """
        error = self.error
        rms = np.sqrt(np.mean(error ** 2, axis=0))
        max_abs = np.max(np.abs(error), axis=0)
        return {
            "rms": dict(zip(self.joint_names, rms.tolist())),
            "max_abs": dict(zip(self.joint_names, max_abs.tolist())),
        }


def _check_text(name: str, value) -> str:
    if not isinstance(value, str):
        raise ILCInputError(f"memory provenance: {name} must be a string, got {value!r}")
    return value


@dataclasses.dataclass(frozen=True)
class MemoryProvenance:
    """Where a memory came from: the fields of ilc_msgs/MemoryProvenance, typed.

    ``source_trial_index`` is the trial whose recording the memory was learned from (0 for an
    initial memory), ``details`` everything without a field of its own (text only, as the
    message's KeyValue pairs carry it: an update law puts its parameters there as JSON).
    The message's ``learned_at`` is not kept: the FeedforwardMemory header stamps the memory.
    """

    law: str = ""
    source_trial_index: int = 0
    source_bags: Tuple[str, ...] = ()
    learner: str = ""
    parameters_digest: str = ""
    details: Mapping[str, str] = dataclasses.field(default_factory=dict)

    def __post_init__(self):
        for name in ("law", "learner", "parameters_digest"):
            _check_text(name, getattr(self, name))
        index = self.source_trial_index
        # uint32 on the wire: refuse here what the message could not carry
        if (isinstance(index, bool) or not isinstance(index, numbers.Integral)
                or not 0 <= index < 2 ** 32):
            raise ILCInputError(
                f"memory provenance: source_trial_index must be a trial index >= 0, got {index!r}")
        object.__setattr__(self, "source_trial_index", int(index))
        # a lone path would otherwise become one bag per character
        if isinstance(self.source_bags, str) or not isinstance(self.source_bags, Iterable):
            raise ILCInputError("memory provenance: source_bags must be a sequence of paths, got "
                                f"{self.source_bags!r}")
        object.__setattr__(self, "source_bags",
                           tuple(_check_text("source_bags entry", bag)
                                 for bag in self.source_bags))
        if not isinstance(self.details, Mapping):
            raise ILCInputError("memory provenance: details must be a mapping of text to text, "
                                f"got {self.details!r}")
        details = {_check_text("details key", key): _check_text(f"details[{key!r}]", value)
                   for key, value in self.details.items()}
        # read-only, so that a frozen provenance cannot change under a memory that shares it
        object.__setattr__(self, "details", types.MappingProxyType(details))

    def __reduce__(self):
        # a mappingproxy cannot be pickled or deep-copied: rebuild from a plain dict
        return (type(self), (self.law, self.source_trial_index, self.source_bags, self.learner,
                             self.parameters_digest, dict(self.details)))


@dataclasses.dataclass(frozen=True)
class Memory(SampledSeries):
    """A learned feedforward memory to be played on trial ``trial_index``, and where it came
    from (``provenance``: the law and trial it was learned from).

    Parameters
    ----------
    joint_names : sequence of str
        The columns' joints, distinct.
    sample_period : float
        s.
    values : array_like, shape (n_samples, n_joints)
        The memory, finite.
    trial_index : int, optional
        The trial it is played on (default 1).
    injection : str, optional
        Where it is played, one of ``INJECTIONS`` (default 'effort').
    provenance : MemoryProvenance, optional
        Where it came from (default: empty).

    Raises
    ------
    ILCInputError
        Duplicate joints, a bad period, values, injection or provenance.
    """

    joint_names: tuple
    sample_period: float
    values: np.ndarray
    trial_index: int = 1
    injection: str = INJECTION_EFFORT
    provenance: MemoryProvenance = dataclasses.field(default_factory=MemoryProvenance)

    def __post_init__(self):
        names = check_joint_names(self.joint_names)
        object.__setattr__(self, "joint_names", names)
        object.__setattr__(self, "sample_period", check_sample_period(self.sample_period))
        object.__setattr__(self, "values", as_series("memory values", self.values, len(names)))
        if self.injection not in INJECTIONS:
            raise ILCInputError(f"injection must be one of {INJECTIONS}, got {self.injection!r}")
        if not isinstance(self.provenance, MemoryProvenance):
            raise ILCInputError("provenance must be a MemoryProvenance, got "
                                f"{type(self.provenance).__name__}")

    @property
    def n_samples(self) -> int:
        """Samples of the memory."""
        return self.values.shape[0]

    @classmethod
    def zeros(cls, joint_names: Sequence[str], sample_period: float, n_samples: int,
              injection: str = INJECTION_EFFORT, trial_index: int = 1) -> "Memory":
        """The zero memory (an initial memory: provenance details say source 'zeros').

        Parameters
        ----------
        joint_names : sequence of str
            The joints.
        sample_period : float
            s.
        n_samples : int
            Positive.
        injection : str, optional
            Default 'effort'.
        trial_index : int, optional
            The trial it is played on (default 1).

        Returns
        -------
        Memory
        """
        if int(n_samples) <= 0:
            raise ILCInputError(f"n_samples must be positive, got {n_samples!r}")
        return cls(tuple(joint_names), sample_period, np.zeros((int(n_samples), len(joint_names))),
                   trial_index=trial_index, injection=injection,
                   provenance=MemoryProvenance(details={"source": "zeros"}))

    def check_matches(self, trial: TrialData) -> None:
        """Refuse a trial this memory does not fit sample for sample.

        Parameters
        ----------
        trial : TrialData
            The trial the memory was played on.

        Raises
        ------
        ILCInputError
            Other joints (or order), length, sample period or injection.
        """
        if self.joint_names != trial.joint_names:
            raise ILCInputError(
                f"memory joints {list(self.joint_names)} do not match trial joints "
                f"{list(trial.joint_names)}")
        if self.n_samples != trial.n_samples:
            raise ILCInputError(
                f"memory has {self.n_samples} samples, trial has {trial.n_samples}")
        if not np.isclose(self.sample_period, trial.sample_period, rtol=1e-9, atol=0.0):
            raise ILCInputError(
                f"memory sample period {self.sample_period} s differs from trial's "
                f"{trial.sample_period} s")
        if self.injection != trial.injection:
            raise ILCInputError(
                f"memory is injected as {self.injection!r}, trial as {trial.injection!r}")
