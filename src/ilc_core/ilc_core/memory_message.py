"""A Memory as an ilc_msgs/FeedforwardMemory, for any library's message classes.

rclpy's generated classes (the nodes) and rosbags' type store (the bags) spell the same
fields, so the packing is written once here: ``build_memory_message`` takes a mapping of
type names ("ilc_msgs/msg/FeedforwardMemory", ...) to constructors, and
``memory_from_message`` reads either kind of object. No ROS import here.
"""

from __future__ import annotations

from typing import Mapping, Optional, Sequence, Tuple

import numpy as np

from ilc_formats.stamps import NANOSECONDS, split_seconds

from ilc_core.trial import (INJECTION_EFFORT, INJECTION_POSITION_REFERENCE, ILCInputError, Memory,
                            MemoryProvenance)

# FeedforwardMemory.INJECTION_EFFORT / INJECTION_POSITION_REFERENCE
INJECTION_CODES = {INJECTION_EFFORT: 0, INJECTION_POSITION_REFERENCE: 1}
_INJECTION_NAMES = {code: name for name, code in INJECTION_CODES.items()}


def build_memory_message(memory: Memory, types: Mapping[str, type],
                         stamp: Tuple[int, int] = (0, 0)):
    """The FeedforwardMemory of ``memory``, values joint-major (layout dims 'joint', 'sample')."""
    n_joints, n_samples = len(memory.joint_names), memory.n_samples
    dims = [types["std_msgs/msg/MultiArrayDimension"](label="joint", size=n_joints,
                                                      stride=n_joints * n_samples),
            types["std_msgs/msg/MultiArrayDimension"](label="sample", size=n_samples,
                                                      stride=n_samples)]
    values = types["std_msgs/msg/Float64MultiArray"](
        layout=types["std_msgs/msg/MultiArrayLayout"](dim=dims, data_offset=0),
        data=np.ascontiguousarray(memory.values.T, dtype=np.float64).ravel())
    provenance = memory.provenance
    details = [types["diagnostic_msgs/msg/KeyValue"](key=key, value=value)
               for key, value in sorted(provenance.details.items())]
    time = types["builtin_interfaces/msg/Time"]
    sec, nanosec = split_seconds(memory.sample_period)
    return types["ilc_msgs/msg/FeedforwardMemory"](
        header=types["std_msgs/msg/Header"](stamp=time(sec=stamp[0], nanosec=stamp[1]),
                                            frame_id=""),
        trial_index=int(memory.trial_index), injection=INJECTION_CODES[memory.injection],
        sample_period=types["builtin_interfaces/msg/Duration"](sec=sec, nanosec=nanosec),
        joint_names=list(memory.joint_names), values=values,
        provenance=types["ilc_msgs/msg/MemoryProvenance"](
            law=provenance.law, source_trial_index=provenance.source_trial_index,
            source_bags=list(provenance.source_bags), learner=provenance.learner,
            learned_at=time(sec=0, nanosec=0), parameters_digest=provenance.parameters_digest,
            details=details))


def memory_from_message(msg, joint_order: Optional[Sequence[str]] = None) -> Memory:
    """The Memory in a FeedforwardMemory, optionally re-ordered to ``joint_order`` by name.

    Raises ILCInputError when the layout does not match the joint names, a requested joint is
    missing, the injection is unknown, or a value is not finite.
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
    if msg.injection not in _INJECTION_NAMES:
        raise ILCInputError(f"FeedforwardMemory.injection {msg.injection} is not a known "
                            "injection")
    values = data.reshape(n_joints, n_samples).T

    if joint_order is not None and list(joint_order):
        missing = [name for name in joint_order if name not in names]
        if missing:
            raise ILCInputError(f"memory has no joint(s) {missing}; it has {names}")
        columns = [names.index(name) for name in joint_order]
        values = values[:, columns]
        names = list(joint_order)

    source = msg.provenance
    provenance = MemoryProvenance(law=source.law,
                                  source_trial_index=int(source.source_trial_index),
                                  source_bags=tuple(source.source_bags), learner=source.learner,
                                  parameters_digest=source.parameters_digest,
                                  details={item.key: item.value for item in source.details})
    period = msg.sample_period.sec + msg.sample_period.nanosec / NANOSECONDS
    return Memory(tuple(names), period, values, trial_index=msg.trial_index,
                  injection=_INJECTION_NAMES[msg.injection], provenance=provenance)
