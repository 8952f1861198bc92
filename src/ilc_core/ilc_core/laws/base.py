"""The interface every update law implements, and the per-joint plumbing they share."""

from __future__ import annotations

import abc
import collections
import dataclasses
import hashlib
import json
import numbers
from typing import Dict, Mapping, Optional, Tuple

import numpy as np

from .. import certificate as certificates
from .. import filters
from ..trial import INJECTIONS, ILCInputError, Memory, MemoryProvenance, TrialData

ContractionTerms = collections.namedtuple("ContractionTerms",
                                          "memory_filter learning_filter signal plant")
ContractionTerms.__doc__ = """Per-joint pieces for the certificate:
u_{k+1} = memory_filter[u_k] + learning_filter[signal], where ``signal`` (a TrialData field or
derived error) responds to the memory as -P[u_k] and ``plant`` says which model P that is.
learning_filter None: the law is not LTI and has no frequency certificate."""

# What the certificate's plant model must be, per signal the learning filter acts on.
PLANT_CLOSED_LOOP = ("w: closed loop from position reference to position (u' responds to the "
                     "memory v as -w v)")
PLANT_REFERENCE_TO_OUTPUT = ("w: closed loop from the (offset) position reference to the measured "
                             "position")


@dataclasses.dataclass(frozen=True)
class UpdateResult:
    """The next memory, what the update did, and (when plant models were given) the
    certificate of the law on them, computed before the update was applied."""

    memory: Memory
    diagnostics: dict
    certificate: Optional[certificates.Certificate] = None


class PerJoint:
    """One value for all joints, or a mapping joint name -> value."""

    def __init__(self, spec, what: str, convert=lambda value: value):
        self.what = what
        if isinstance(spec, Mapping):
            if not spec:
                raise ILCInputError(f"{what}: empty mapping")
            self.mapping = {str(name): convert(value) for name, value in spec.items()}
            self.shared = None
        else:
            self.mapping = None
            self.shared = convert(spec)

    def for_joint(self, joint: str):
        if self.mapping is None:
            return self.shared
        if joint not in self.mapping:
            raise ILCInputError(f"{self.what}: no value for joint {joint!r} (have "
                                f"{sorted(self.mapping)})")
        return self.mapping[joint]

    def groups(self, joint_names):
        """[(value, [column indices])], joints sharing one object grouped so they filter
        together."""
        grouped = {}
        for column, joint in enumerate(joint_names):
            value = self.for_joint(joint)
            grouped.setdefault(id(value), (value, []))[1].append(column)
        return list(grouped.values())

    def describe(self, describe_value):
        if self.mapping is None:
            return describe_value(self.shared)
        return {name: describe_value(value) for name, value in self.mapping.items()}


def per_joint_filters(spec, what: str) -> PerJoint:
    return PerJoint(spec, what, filters.as_filter)


def _check_gain(value):
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not np.isfinite(value):
        raise ILCInputError(f"gain must be a finite real number, got {value!r}")
    return float(value)


def per_joint_gains(spec, what: str) -> PerJoint:
    def convert(value):
        try:
            return _check_gain(value)
        except ILCInputError as error:
            raise ILCInputError(f"{what}: {error}") from None
    return PerJoint(spec, what, convert)


def apply_per_joint(per_joint: PerJoint, series: np.ndarray, joint_names,
                    sample_period) -> np.ndarray:
    groups = per_joint.groups(joint_names)
    if len(groups) == 1:  # one filter for every joint: no column gather/scatter
        return groups[0][0].apply(series, sample_period)
    out = np.empty_like(series)
    for filter_object, columns in groups:
        out[:, columns] = filter_object.apply(series[:, columns], sample_period)
    return out


def _describe_filter(value):
    return value.describe()


class UpdateLaw(abc.ABC):
    """An ILC update law: memory k and trial k -> memory k + 1.

    A law provides ``parameters``, ``contraction_terms`` and ``_next_values``; ``update`` (the
    same for every law) checks the inputs, computes the certificate when asked, and packs the
    next ``Memory`` with its provenance. A law that also carries an estimate from trial to trial
    is a ``StatefulLaw``.

    Attributes
    ----------
    name : str
        The law's name: the scenario files' ``law.type``, written into provenance.
    injection : str
        Where the learned memory is played, one of ``trial.INJECTIONS``.
    """

    name: str = "update_law"
    injection: str = "effort"

    @abc.abstractmethod
    def parameters(self) -> dict:
        """The law's settings, JSON-serialisable (numpy values allowed).

        Returns
        -------
        dict
            Parameter name -> value; ``provenance`` writes it with every memory.
        """

    @abc.abstractmethod
    def contraction_terms(self, joint: str) -> ContractionTerms:
        """The per-joint pieces the frequency and lifted certificates evaluate.

        Parameters
        ----------
        joint : str
            Joint name.

        Returns
        -------
        ContractionTerms
            Memory filter, learning filter (None: no LTI certificate), the signal the
            learning filter acts on, and which plant model the certificate needs.

        Raises
        ------
        ILCInputError
            The law has no value for ``joint``.
        """

    @abc.abstractmethod
    def _next_values(self, trial: TrialData, memory: Memory) -> Tuple[np.ndarray, dict]:
        """The next memory's values (n_samples x n_joints) and the law's own diagnostics,
        from inputs ``update`` has already checked."""

    def check_inputs(self, trial, memory) -> None:
        """Refuse a trial and memory this law cannot learn from.

        Parameters
        ----------
        trial : TrialData
            Trial k.
        memory : Memory
            The memory played on trial k.

        Raises
        ------
        ILCInputError
            Wrong types, another injection than the law's, or a memory that does not match the
            trial (joints, sample period, length).
        """
        if not isinstance(trial, TrialData):
            raise ILCInputError(
                f"{self.name}: trial must be a TrialData, got {type(trial).__name__}")
        if not isinstance(memory, Memory):
            raise ILCInputError(
                f"{self.name}: memory must be a Memory, got {type(memory).__name__}")
        if memory.injection != self.injection:
            raise ILCInputError(
                f"{self.name} injects as {self.injection!r}, "
                f"memory is injected as {memory.injection!r}")
        memory.check_matches(trial)

    def update(self, trial: TrialData, memory: Memory, plants=None,
               margin: float = certificates.KAVLI_MARGIN, lifted: bool = False) -> UpdateResult:
        """Memory k and trial k (aligned, in the memory's joint order) -> memory k + 1.

        Parameters
        ----------
        trial : TrialData
            Trial k, recorded with ``memory`` applied.
        memory : Memory
            Memory k, injected as the law's ``injection``.
        plants : model, mapping or None, optional
            The models the certificate evaluates, as ``certificate.certify`` takes them
            ({joint: model or {name: model}}, or one for all). None (default): no certificate.
        margin : float, optional
            Contraction margin of the certificate's verdict (default ``KAVLI_MARGIN``).
        lifted : bool, optional
            Add the finite-trial (lifted) test for this trial's length; dense N x N, so keep
            it for short trials. Default False.

        Returns
        -------
        UpdateResult
            The next memory (trial index k + 1, with provenance), diagnostics, and the
            certificate (None without ``plants``), computed before the update was applied. A
            learner's divergence guard reads ``result.certificate.verdict`` before it accepts
            ``result.memory``.

        Raises
        ------
        ILCInputError
            Inputs ``check_inputs`` refuses, a signal the law needs was not recorded, or the
            update produced non-finite values.
        """
        self.check_inputs(trial, memory)
        verdict = None
        if plants is not None:
            verdict = certificates.certify(self, plants, trial.sample_period,
                                           joints=trial.joint_names,
                                           n_samples=trial.n_samples if lifted else None,
                                           margin=margin)
        values, diagnostics = self._next_values(trial, memory)
        values = np.asarray(values, dtype=float)
        if not np.all(np.isfinite(values)):
            raise ILCInputError(
                f"{self.name}: the update produced non-finite values (diverged input?)")
        change = values - memory.values
        error = trial.error
        n_samples = trial.n_samples
        diagnostics = dict(diagnostics)
        names = trial.joint_names
        diagnostics.update({
            "law": self.name,
            "update_rms": dict(zip(names, np.sqrt(np.einsum("ij,ij->j", change, change)
                                                  / n_samples).tolist())),
            "update_max_abs": dict(zip(names, np.abs(change).max(axis=0).tolist())),
            "error_rms": dict(zip(names, np.sqrt(np.einsum("ij,ij->j", error, error)
                                                 / n_samples).tolist())),
            "applied_vs_memory_max_abs": float(np.abs(trial.feedforward - memory.values).max()),
        })
        next_memory = Memory(names, trial.sample_period, values,
                             trial_index=trial.trial_index + 1, injection=self.injection,
                             provenance=self.provenance(trial))
        return UpdateResult(next_memory, diagnostics, verdict)

    def provenance(self, trial: TrialData) -> MemoryProvenance:
        """Where a memory learned from ``trial`` by this law comes from.

        Parameters
        ----------
        trial : TrialData
            The trial the memory is learned from.

        Returns
        -------
        MemoryProvenance
            The law, the trial, and the law's parameters as JSON (in details, with their
            digest to tell runs apart).
        """
        parameters = parameters_json(self.parameters())
        digest = hashlib.sha256(parameters.encode()).hexdigest()[:16]
        return MemoryProvenance(law=self.name, source_trial_index=trial.trial_index,
                                parameters_digest=digest, details={"parameters": parameters})


class StatefulLaw(UpdateLaw):
    """An update law that keeps an estimate between trials (Oh-Bien-Suh's recursive least
    squares). A learner saves ``state()`` with every memory so that a restart resumes the
    estimate, copies the law for a dry run, and calls ``reset()`` when its store is emptied;
    callers tell such a law by ``isinstance(law, StatefulLaw)``.
    """

    @abc.abstractmethod
    def state(self) -> Dict[str, np.ndarray]:
        """The estimate the law carries from trial to trial.

        Returns
        -------
        dict of str to numpy.ndarray
            Named arrays (what ``numpy.savez`` writes), enough for ``load_state`` to continue.
        """

    @abc.abstractmethod
    def load_state(self, arrays: Mapping[str, np.ndarray]) -> None:
        """Continue from an estimate ``state()`` returned, possibly in another process.

        Parameters
        ----------
        arrays : mapping of str to numpy.ndarray
            What ``state()`` returned.
        """

    @abc.abstractmethod
    def reset(self) -> None:
        """Forget every estimate: the next update starts from the law's initial model."""


def _json_value(value):
    # parameters may hold numpy scalars or arrays (gains, forgetting factors)
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"{type(value).__name__} is not JSON serializable")


def parameters_json(parameters: Mapping) -> str:
    """A law's ``parameters()`` as compact JSON text, keys sorted so equal settings give equal
    text."""
    return json.dumps(parameters, sort_keys=True, separators=(",", ":"), default=_json_value)


def check_injection(injection: str) -> str:
    if injection not in INJECTIONS:
        raise ILCInputError(f"injection must be one of {INJECTIONS}, got {injection!r}")
    return injection
