"""``plant.identified``: the loop ``ilc identify --out`` found, read back as the certificate's
model.

Given after a scenario's file (``ilc analyze PARAMS ID.yaml``, or inside a file ``ilc design``
wrote), it replaces the scenario's stated models in the certificate: what the trials measured
is the loop the law will learn through, not what the datasheet said. Its uncertainty becomes
the certificate's amplitude/phase window (``analysis``), evaluated over the window's interior.
"""

from __future__ import annotations

from typing import Optional

import numpy as np

from ilc_core.identification.from_trials import LearnedSignal
from ilc_core.identification.identified_loop import IdentifiedJointLoop, IdentifiedLoop
from ilc_core.trial import ILCInputError
from ilc_formats.parameter_files import ParameterError, Parameters

MODEL_NAME = "identified"


def identified_from_parameters(parameters: Parameters, joint_names,
                               sample_period: float) -> Optional[IdentifiedLoop]:
    section = parameters.section("plant.identified")
    if not section.names():
        return None
    signal = LearnedSignal(section.string("signal",
                                          choices=[signal.value for signal in LearnedSignal]))
    expected = LearnedSignal.of_law(parameters.string("law.type", ""))
    if signal is not expected:
        raise ParameterError(f"{parameters.source}: plant.identified is the loop of "
                             f"{signal.value}, but law {parameters.string('law.type', '')!r} "
                             f"learns from {expected.value}: identify with this scenario's law")
    joints = {}
    for joint in joint_names:
        if not section.has(joint):
            raise ParameterError(f"{parameters.source}: plant.identified has no loop of joint "
                                 f"{joint!r} (it holds {section.strings('joints', [])})")
        entry = section.section(joint)
        period = entry.number("sample_period", strictly_positive=True)
        if abs(period - sample_period) > 1e-12 * sample_period:
            raise ParameterError(f"{parameters.source}: plant.identified.{joint} was sampled at "
                                 f"{period:g} s, the scenario at {sample_period:g} s")
        frequencies, radius = entry.numbers("frequency_hz"), entry.numbers("relative_radius")
        if len(frequencies) != len(radius) or not frequencies or np.any(np.diff(frequencies) <= 0):
            raise ParameterError(f"{parameters.source}: plant.identified.{joint}: frequency_hz "
                                 "must rise and match relative_radius in length")
        try:
            joints[joint] = IdentifiedJointLoop(
                joint, tuple(entry.numbers("a")), tuple(entry.numbers("b")),
                entry.integer("delay", 1, minimum=0), period, np.asarray(frequencies),
                np.asarray(radius), np.asarray(entry.numbers("error_frequency_hz", [])),
                np.asarray(entry.numbers("error_psd", [])))
            joints[joint].model()
        except ILCInputError as error:
            raise ParameterError(f"{parameters.source}: plant.identified.{joint}: "
                                 f"{error}") from None
    return IdentifiedLoop(signal, joints, section.number("unknown_gain_factor", 10.0, minimum=1.0),
                          section.string("source", ""))
