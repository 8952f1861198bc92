"""Conversions between the core's values and ilc_msgs messages.

Kept out of ``ilc_learner.core`` so the engine never needs the ROS message
packages; the nodes and the bag tools use these.
"""

from __future__ import annotations

from typing import Optional, Sequence

import numpy as np
from builtin_interfaces.msg import Duration
from diagnostic_msgs.msg import KeyValue
from ilc_msgs.msg import FeedforwardMemory
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from ilc_learner.core.trial import (INJECTION_EFFORT, INJECTION_POSITION_REFERENCE,
                                    ILCInputError, Memory)

_INJECTION_TO_MSG = {
    INJECTION_EFFORT: FeedforwardMemory.INJECTION_EFFORT,
    INJECTION_POSITION_REFERENCE: FeedforwardMemory.INJECTION_POSITION_REFERENCE,
}
_INJECTION_FROM_MSG = {value: key for key, value in _INJECTION_TO_MSG.items()}
# Provenance keys that have a field of their own in MemoryProvenance.
_PROVENANCE_FIELDS = ("law", "source_trial_index", "source_bags", "learner", "parameters_digest")


def duration_from_seconds(seconds: float) -> Duration:
    nanoseconds = int(round(float(seconds) * 1e9))
    return Duration(sec=nanoseconds // 1_000_000_000, nanosec=nanoseconds % 1_000_000_000)


def seconds_from_duration(duration: Duration) -> float:
    return duration.sec + duration.nanosec * 1e-9


def memory_to_msg(memory: Memory, stamp=None) -> FeedforwardMemory:
    """Pack a Memory into a FeedforwardMemory (joint-major Float64MultiArray)."""
    n_joints = len(memory.joint_names)
    n_samples = memory.n_samples
    values = Float64MultiArray()
    values.layout.dim = [
        MultiArrayDimension(label="joint", size=n_joints, stride=n_joints * n_samples),
        MultiArrayDimension(label="sample", size=n_samples, stride=n_samples),
    ]
    # joint-major: transpose the (n_samples, n_joints) core layout
    values.data = np.ascontiguousarray(memory.values.T).ravel()

    msg = FeedforwardMemory()
    if stamp is not None:
        msg.header.stamp = stamp
    msg.trial_index = int(memory.trial_index)
    msg.injection = _INJECTION_TO_MSG[memory.injection]
    msg.sample_period = duration_from_seconds(memory.sample_period)
    msg.joint_names = list(memory.joint_names)
    msg.values = values

    provenance = memory.provenance
    msg.provenance.law = str(provenance.get("law", ""))
    msg.provenance.source_trial_index = int(provenance.get("source_trial_index", 0))
    msg.provenance.source_bags = [str(bag) for bag in provenance.get("source_bags", ())]
    msg.provenance.learner = str(provenance.get("learner", ""))
    msg.provenance.parameters_digest = str(provenance.get("parameters_digest", ""))
    msg.provenance.details = [KeyValue(key=str(key), value=str(value))
                              for key, value in sorted(provenance.items())
                              if key not in _PROVENANCE_FIELDS]
    return msg


def memory_from_msg(msg: FeedforwardMemory,
                    joint_order: Optional[Sequence[str]] = None) -> Memory:
    """Unpack a FeedforwardMemory, optionally re-ordered to ``joint_order`` by name.

    Raises ILCInputError when the layout does not match the joint names, a
    requested joint is missing, or a value is not finite.
    """
    names = list(msg.joint_names)
    dims = msg.values.layout.dim
    if len(dims) != 2 or dims[0].label != "joint" or dims[1].label != "sample":
        raise ILCInputError(
            "FeedforwardMemory.values must have layout dims ['joint', 'sample'], got "
            f"{[dim.label for dim in dims]}")
    n_joints, n_samples = dims[0].size, dims[1].size
    if n_joints != len(names):
        raise ILCInputError(
            f"FeedforwardMemory has {len(names)} joint names but layout says {n_joints} joints")
    data = np.asarray(msg.values.data, dtype=float)
    if data.size != n_joints * n_samples:
        raise ILCInputError(
            f"FeedforwardMemory has {data.size} values, layout says {n_joints} x {n_samples}")
    if msg.injection not in _INJECTION_FROM_MSG:
        raise ILCInputError(f"FeedforwardMemory.injection {msg.injection} is not a known injection")
    values = data.reshape(n_joints, n_samples).T

    if joint_order is not None and list(joint_order):
        missing = [name for name in joint_order if name not in names]
        if missing:
            raise ILCInputError(f"memory has no joint(s) {missing}; it has {names}")
        columns = [names.index(name) for name in joint_order]
        values = values[:, columns]
        names = list(joint_order)

    provenance = {"law": msg.provenance.law,
                  "source_trial_index": msg.provenance.source_trial_index,
                  "source_bags": list(msg.provenance.source_bags),
                  "learner": msg.provenance.learner,
                  "parameters_digest": msg.provenance.parameters_digest}
    provenance.update({item.key: item.value for item in msg.provenance.details})
    return Memory(tuple(names), seconds_from_duration(msg.sample_period), values,
                  trial_index=msg.trial_index, injection=_INJECTION_FROM_MSG[msg.injection],
                  provenance=provenance)
