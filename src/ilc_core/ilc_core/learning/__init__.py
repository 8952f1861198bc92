"""Learning from recorded trials, without ROS: what the learner node and ``ilc learn`` share.

* ``session.LearningSession``: trial bags in, the next memory out, under the certificate and the
  divergence guard (``session.GuardSettings``), into the store;
* ``store.MemoryStore``: every trial's memory, report and provenance, crash-safe;
* ``records``: the typed reports and certificates the store keeps and the node publishes;
* ``bandwidth``: how the guard narrows a filter-pair law's learning bandwidth;
* ``envelope.SafetyEnvelope``: the limits a memory must keep before it is served (guard.max_*);
* ``retention.RetentionPolicy``: what a long run keeps of the memories and the bags (retention.*).
"""

from ilc_core.learning.records import (Action, CertificateRecord, JointCertificateRecord,
                                       LearningReport, ScenarioIdentity)
from ilc_core.learning.admission import BagRefused, confine
from ilc_core.learning.envelope import (EnvelopeAction, EnvelopeOutcome, EnvelopeRecord,
                                        SafetyEnvelope)
from ilc_core.learning.guard import GuardSettings
from ilc_core.learning.retention import RetentionPolicy
from ilc_core.learning.session import LawMayDiverge, LearningSession, ServedMemory
from ilc_core.learning.store import MemoryStore, StoreError, StoreState, read_memory

__all__ = ["Action", "BagRefused", "CertificateRecord", "EnvelopeAction", "EnvelopeOutcome",
           "EnvelopeRecord", "GuardSettings", "JointCertificateRecord", "LawMayDiverge",
           "LearningReport", "LearningSession", "MemoryStore", "RetentionPolicy", "SafetyEnvelope",
           "ScenarioIdentity", "ServedMemory", "StoreError", "StoreState", "confine",
           "read_memory"]
