"""Filters from parameters: one section describes one filter (or one per joint).

A section with a ``type`` is one filter for every joint; a section without one
holds a sub-section per joint name. Types and their keys:

    gain                      value
    transfer_function         num, den (powers of s, descending), lead (s, default 0),
                              application: causal (default) | zero_phase,
                              discretization: bilinear (default) | zoh | ...
    discrete_transfer_function num, den (powers of z^-1), shift (samples, default 0)
    fir                       taps, origin (index of the lag-0 tap; default centred)
    windowed_sinc             cutoff_hz, taps (odd count), window (hann), window_definition
                              (oppenheim_schafer, Kavli's Table 2 | scipy)
    wcam                      order, repeats (De Luca & Ulivi 1992, eq. 12, 21)
    time_lead                 seconds
    inverse_ar                coefficients [a0..a4], or model: the name of an AR model of the
                              plant set (Kavli's anticausal inverse of z^-1/A(z^-1))
    arx_inverse               a, b, delay: the stable non-causal inverse of z^-delay b / a (an
                              identified ARX model; ilc design writes it)
    cascade                   stages: [names of sub-sections, applied in order]

FIR-like filters take ``padding`` (constant | reflect | reflect_odd | zero | periodic):
how the trial's edges are extended, see ilc_core.filters; ``fir`` and
``inverse_ar`` also take ``end`` (pad | hold; inverse_ar defaults to hold): whether
outputs that need samples past the end come from the padding or hold the last
output computed from recorded data.
"""

from __future__ import annotations

from typing import Callable, Optional

from ilc_core import filters, systems
from ilc_core.inverse_filter import StableInverse
from ilc_core.trial import ILCInputError
from ilc_core.laws import inverse_ar_model
from ilc_formats.parameter_files import ParameterError, Parameters

FILTER_TYPES = ("gain", "transfer_function", "discrete_transfer_function", "fir", "windowed_sinc",
                "wcam", "time_lead", "inverse_ar", "arx_inverse", "cascade")

ArModelLookup = Callable[[str], list]


def _padding(section: Parameters) -> str:
    return filters.check_padding(section.string("padding", filters.DEFAULT_PADDING))


def build_filter(section: Parameters, sample_period: float,
                 ar_models: Optional[ArModelLookup] = None) -> filters.Filter:
    """One filter from a section that has a ``type``."""
    kind = section.string("type", choices=FILTER_TYPES)
    if kind == "gain":
        return filters.Gain(section.number("value"))
    if kind == "transfer_function":
        model = systems.TransferFunction(section.numbers("num"), section.numbers("den"))
        application = section.string("application", "causal", choices=("causal", "zero_phase"))
        method = section.string("discretization", "bilinear")
        rational = (filters.CausalIIR(model, method=method) if application == "causal"
                    else filters.ZeroPhaseIIR(model, padding=_padding(section), method=method))
        lead = section.number("lead", 0.0)
        return (rational if lead == 0.0
                else filters.Cascade(rational, filters.time_lead(lead, _padding(section))))
    if kind == "discrete_transfer_function":
        model = systems.DiscreteTransferFunction(section.numbers("num"), section.numbers("den"),
                                                 sample_period, shift=section.integer("shift", 0))
        return filters.as_filter(model)
    if kind == "fir":
        taps = section.numbers("taps")
        origin = section.integer("origin", (len(taps) - 1) // 2, minimum=0)
        return filters.FIR(systems.FIRFilter(taps, sample_period, origin=origin),
                           padding=_padding(section),
                           end=section.string("end", "pad", choices=filters.END_POLICIES))
    if kind == "windowed_sinc":
        return filters.windowed_sinc_lowpass(
            section.number("cutoff_hz", strictly_positive=True),
            section.integer("taps", minimum=1), sample_period,
            window=section.string("window", "hann"),
            definition=section.string("window_definition", "oppenheim_schafer"),
            padding=_padding(section))
    if kind == "wcam":
        return filters.wcam(section.integer("order", 1, minimum=1),
                            section.integer("repeats", 1, minimum=1), padding=_padding(section))
    if kind == "time_lead":
        return filters.time_lead(section.number("seconds"), _padding(section))
    if kind == "inverse_ar":
        if section.has("coefficients"):
            coefficients = section.numbers("coefficients")
        else:
            if ar_models is None:
                raise ParameterError(f"{section.source}: {section.prefix}.model names a plant AR "
                                     "model, but this plant has none")
            coefficients = ar_models(section.string("model"))
        return filters.FIR(inverse_ar_model(coefficients, sample_period),
                           padding=_padding(section),
                           end=section.string("end", "hold", choices=filters.END_POLICIES))
    if kind == "arx_inverse":
        try:
            return StableInverse(section.numbers("a"), section.numbers("b"),
                                 section.integer("delay", 0, minimum=0))
        except ILCInputError as error:
            raise ParameterError(f"{section.source}: {section.prefix}: {error}") from None
    stages = section.strings("stages")
    if not stages:
        raise ParameterError(f"{section.source}: {section.prefix}.stages is empty")
    return filters.Cascade(*(build_filter(section.section(stage), sample_period, ar_models)
                             for stage in stages))


def build_filters(section: Parameters, joint_names, sample_period: float,
                  ar_models: Optional[ArModelLookup] = None):
    """A filter for all joints, or {joint: filter} when the section has one sub-section per
    joint."""
    if section.has("type"):
        return build_filter(section, sample_period, ar_models)
    children = section.names()
    if not children:
        raise ParameterError(f"{section.source}: filter {section.prefix!r} is missing")
    unknown = sorted(set(children) - set(joint_names))
    missing = [joint for joint in joint_names if joint not in children]
    if unknown or missing:
        raise ParameterError(
            f"{section.source}: filter {section.prefix!r} has neither a 'type' nor one "
            f"sub-section per joint (joints {list(joint_names)}; unknown {unknown}, missing "
            f"{missing})")
    return {joint: build_filter(section.section(joint), sample_period, ar_models)
            for joint in joint_names}
