"""What the learner keeps and reports, typed: the action on a trial, its report, the certificate
as stored, and the identity of the scenario a store belongs to.

Each has ``to_dict``/``from_dict`` for the store's JSON files; the learner node turns them into
ilc_msgs messages field by field (TrialReport, ConvergenceCertificate, JointCertificate).
"""

from __future__ import annotations

import dataclasses
import enum
import hashlib
import math
from typing import Dict, Mapping, Optional, Tuple

import numpy as np

from ilc_core.certificate import VERDICTS
from ilc_core.learning.envelope import EnvelopeRecord
from ilc_core.learning.floor_tracking import FloorRecord


class Action(enum.Enum):
    """What the learner did with a trial (TrialReport.ACTION_*)."""

    UPDATED = "updated"          # a new memory was learned and is in force for the next trial
    HELD = "held"                # the memory in force is kept (the update would not be safe)
    # the trial was unusable (aborted, damaged, mismatched): nothing learned
    REJECTED = "rejected"
    ROLLED_BACK = "rolled_back"  # the error grew: the best stored memory is back in force


@dataclasses.dataclass(frozen=True)
class JointCertificateRecord:
    joint_name: str
    model_name: str
    verdict: str
    max_contraction: float
    max_contraction_hz: Optional[float]      # None for the time-domain condition
    bands_above_one: Tuple[Tuple[float, float], ...]
    bands_above_margin: Tuple[Tuple[float, float], ...]
    lifted_spectral_radius: Optional[float]
    lifted_max_singular_value: Optional[float]
    summary: str


@dataclasses.dataclass(frozen=True)
class CertificateRecord:
    """A certificate as the store keeps it and ConvergenceCertificate carries it (no curves)."""

    verdict: str
    summary: str
    margin: float
    worst_contraction: float
    worst_contraction_hz: Optional[float]
    joints: Tuple[JointCertificateRecord, ...]

    @classmethod
    def from_analysis(cls, analysis, margin: float) -> "CertificateRecord":
        """From ``scenario.analysis.analyze``'s result (frequency or time-domain entries)."""
        entries = [entry.to_dict() for entry in analysis.entries]
        worst = max(entries, key=lambda entry: (VERDICTS.index(entry["verdict"]),
                                                entry["max_contraction"]))
        return cls(
            verdict=analysis.verdict, summary=analysis.summary, margin=float(margin),
            worst_contraction=float(worst["max_contraction"]),
            worst_contraction_hz=_optional_float(worst.get("max_contraction_hz")),
            joints=tuple(JointCertificateRecord(
                joint_name=entry["name"], model_name=str(entry["model"]), verdict=entry["verdict"],
                max_contraction=float(entry["max_contraction"]),
                max_contraction_hz=_optional_float(entry.get("max_contraction_hz")),
                bands_above_one=_bands(entry["bands_above_1"]),
                bands_above_margin=_bands(entry["bands_above_margin"]),
                lifted_spectral_radius=_optional_float(entry.get("lifted_spectral_radius")),
                lifted_max_singular_value=_optional_float(entry.get("lifted_max_singular_value")),
                summary=entry["summary"]) for entry in entries))

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping) -> "CertificateRecord":
        joints = tuple(
            JointCertificateRecord(**{**entry, "bands_above_one": _bands(entry["bands_above_one"]),
                                      "bands_above_margin": _bands(entry["bands_above_margin"])})
            for entry in data["joints"])
        return cls(**{**data, "joints": joints})


def _bands(bands) -> Tuple[Tuple[float, float], ...]:
    return tuple((float(low), float(high)) for low, high in bands)


def _optional_float(value) -> Optional[float]:
    return None if value is None or not math.isfinite(float(value)) else float(value)


@dataclasses.dataclass(frozen=True)
class LearningReport:
    """What the learner made of one trial. ``next_trial_index`` is the next trial to run;
    ``memory_in_force`` the memory it will play, named by the trial it was learned for (0: the zero
    memory; lower than next_trial_index when an update was held, rejected or rolled back)."""

    trial_index: int
    bag_path: str
    action: Action
    reason: str
    joint_names: Tuple[str, ...] = ()
    rms_error: Tuple[float, ...] = ()
    max_abs_error: Tuple[float, ...] = ()
    next_trial_index: int = 0
    memory_in_force: int = 0
    certificate: Optional[CertificateRecord] = None
    learning_bandwidth_hz: Optional[float] = None
    update_seconds: float = 0.0
    notes: Tuple[str, ...] = ()
    # the safety envelope's check of the memory learned (None: none made)
    envelope: Optional[EnvelopeRecord] = None
    # the measured noise floor after this trial (None: not enough settled trials yet), and per
    # joint whether this trial's RMS error is at it (empty without an estimate)
    floor: Optional[FloorRecord] = None
    at_floor: Tuple[bool, ...] = ()

    @property
    def error_norm(self) -> float:
        """RMS over every joint and sample: the norm the divergence guard compares."""
        return float(np.sqrt(np.mean(np.square(self.rms_error)))) if self.rms_error else math.nan

    def rms(self) -> Dict[str, float]:
        return dict(zip(self.joint_names, self.rms_error))

    def max_abs(self) -> Dict[str, float]:
        return dict(zip(self.joint_names, self.max_abs_error))

    def to_dict(self) -> dict:
        data = dataclasses.asdict(self)
        data["action"] = self.action.value
        data["certificate"] = None if self.certificate is None else self.certificate.to_dict()
        data["envelope"] = None if self.envelope is None else self.envelope.to_dict()
        data["floor"] = None if self.floor is None else self.floor.to_dict()
        return data

    @classmethod
    def from_dict(cls, data: Mapping) -> "LearningReport":
        values = dict(data)
        values["action"] = Action(values["action"])
        values["certificate"] = (None if values.get("certificate") is None
                                 else CertificateRecord.from_dict(values["certificate"]))
        # reports stored before the safety envelope have no "envelope"
        values["envelope"] = (None if values.get("envelope") is None
                              else EnvelopeRecord.from_dict(values["envelope"]))
        # reports stored before the noise floor have no "floor"
        values["floor"] = (None if values.get("floor") is None
                           else FloorRecord.from_dict(values["floor"]))
        for key in ("joint_names", "rms_error", "max_abs_error", "notes", "at_floor"):
            values[key] = tuple(values.get(key, ()))
        return cls(**values)


@dataclasses.dataclass(frozen=True)
class ScenarioIdentity:
    """What a memory store is valid for: a store made with another reference, other joints, another
    sample period, trial length or injection is refused, never mixed in."""

    joint_names: Tuple[str, ...]
    sample_period: float
    n_samples: int
    injection: str
    reference_digest: str
    law: str

    @staticmethod
    def digest(reference_position: np.ndarray) -> str:
        """sha256 of the reference positions rounded to 1e-12 rad (what a re-built reference
        reproduces exactly, whatever the float noise of its construction)."""
        # + 0.0: no -0.0
        rounded = np.round(np.ascontiguousarray(reference_position, dtype=float), 12) + 0.0
        return hashlib.sha256(rounded.tobytes()).hexdigest()[:32]

    def mismatch(self, other: "ScenarioIdentity") -> Optional[str]:
        """None when ``other`` is the same scenario, else what differs, in words."""
        problems = []
        if self.joint_names != other.joint_names:
            problems.append(f"joints {list(other.joint_names)} "
                            f"instead of {list(self.joint_names)}")
        if not math.isclose(self.sample_period, other.sample_period, rel_tol=1e-9):
            problems.append(f"sample period {other.sample_period:g} s "
                            f"instead of {self.sample_period:g} s")
        if self.n_samples != other.n_samples:
            problems.append(f"{other.n_samples} samples instead of {self.n_samples}")
        if self.injection != other.injection:
            problems.append(f"injection {other.injection} instead of {self.injection}")
        if self.reference_digest != other.reference_digest:
            problems.append("another reference trajectory")
        if self.law != other.law:
            problems.append(f"law {other.law} instead of {self.law}")
        return "; ".join(problems) or None

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping) -> "ScenarioIdentity":
        return cls(**{**data, "joint_names": tuple(data["joint_names"])})
