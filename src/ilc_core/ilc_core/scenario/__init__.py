"""Scenarios: a plant, its feedback loop, a reference, a learning law, from parameter files.

A scenario is one or more ROS 2 parameter files merged in order (later files
override earlier ones, as repeated ``--params-file`` do), plus ``key=value``
overrides: ``load_scenario(['params/kavli_1992.yaml'], ['law.memory_filter.cutoff_hz=6'])``.
"""

from __future__ import annotations

import dataclasses
import pathlib
from typing import Any, Iterable, Mapping, Optional, Sequence

import yaml

from ilc_core.laws import UpdateLaw
from ilc_formats.parameter_files import ParameterError, Parameters, flatten, load_parameter_file
from ilc_core.identification.excitation import ExcitationSchedule
from ilc_core.scenario.excitation_spec import excitation_schedule
from ilc_core.scenario.law_spec import build_law
from ilc_core.scenario.plant_spec import PlantSetup, build_plant

TOLERANCE_SIGNALS = ("position", "state")


@dataclasses.dataclass
class Scenario:
    name: str
    description: str
    parameters: Parameters
    plant: PlantSetup
    law: UpdateLaw
    trials: int
    tolerance: float            # 0: none
    tolerance_on: str           # 'position' error, or 'state' (position and velocity, max-norm)
    margin: float
    seed: int
    sources: tuple
    # the simulated robot of `ilc run` (params/sim_<robot>.yaml); "" when none
    robot: str = ""
    excitation: Optional[ExcitationSchedule] = None   # identification trials (excitation.*)


def parse_override(text: str) -> tuple:
    """'law.alpha.value=0.5' -> ('law.alpha.value', 0.5); the value is read as YAML."""
    key, separator, value = text.partition("=")
    if not separator or not key.strip():
        raise ParameterError(f"override {text!r} is not of the form name=value")
    try:
        parsed = yaml.safe_load(value)
    except yaml.YAMLError as error:
        raise ParameterError(f"override {text!r}: value is not valid YAML: {error}") from None
    return key.strip(), parsed


def _read_parameter_file(path) -> dict:
    """load_parameter_file, with the file system's refusals (a directory, no permission, not
    text) said as the bad input they are."""
    if pathlib.Path(path).is_dir():
        raise ParameterError(f"parameter file {path} is a directory")
    try:
        return load_parameter_file(path)
    except OSError as error:
        raise ParameterError(f"parameter file {path} cannot be read: "
                             f"{error.strerror or error}") from None
    except UnicodeDecodeError as error:
        raise ParameterError(f"parameter file {path} is not UTF-8 text ({error.reason} at byte "
                             f"{error.start})"
                             ) from None


def merge_parameters(paths: Sequence, overrides: Iterable[str] = ()) -> dict:
    if not paths:
        raise ParameterError("no parameter file given")
    merged: dict = {}
    for path in paths:
        merged.update(_read_parameter_file(path))
    for text in overrides:
        key, value = parse_override(text)
        merged.update(flatten({key: value}, source=f"override {text!r}"))
    return merged


def load_scenario(paths: Sequence, overrides: Iterable[str] = ()) -> Scenario:
    sources = tuple(str(pathlib.Path(path)) for path in paths)
    return scenario_from_parameters(merge_parameters(paths, overrides), " + ".join(sources),
                                    default_name=pathlib.Path(sources[0]).stem, sources=sources)


def scenario_from_parameters(flat: Mapping[str, Any], source: str, default_name: str = "scenario",
                             sources: Sequence[str] = ()) -> Scenario:
    """A scenario from flat dotted parameters, e.g. those a node was started with."""
    parameters = Parameters(flat, source=source)
    plant = build_plant(parameters)
    law = build_law(parameters, plant)
    section = parameters.section("scenario")
    excitation = excitation_schedule(parameters, plant.joint_names, plant.loop.injection,
                                     plant.sample_period)
    return Scenario(
        name=section.string("name", default_name),
        description=section.string("description", ""),
        parameters=parameters, plant=plant, law=law,
        trials=section.integer("trials", 10, minimum=1),
        tolerance=section.number("tolerance", 0.0, minimum=0.0),
        tolerance_on=section.string("tolerance_on", "position", choices=TOLERANCE_SIGNALS),
        margin=parameters.number("certificate.margin", 2 ** -0.5, minimum=1e-6, maximum=1.0),
        seed=section.integer("seed", 0, minimum=0),
        sources=tuple(sources), robot=section.string("robot", ""), excitation=excitation)
