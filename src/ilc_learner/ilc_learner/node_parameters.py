"""The learner node's parameters: its own table, and the scenario's parameters it is started
with.

The learner takes the same scenario parameter files as ``ilc analyze`` (``--params-file
params/deluca_paesano_ulivi_1989.yaml``): every parameter it is given that is not one of its own
is a scenario parameter (plant.*, law.*, reference.*, certificate.*, ...), declared with its
value and checked by building the scenario. The law's parameters (law.*) and the guard's can be
changed at run time (``ros2 param set``); the change is checked by building the law again and
applies to the next update (a law whose certificate says may_diverge is refused, with the
certificate's summary, unless guard.allow_may_diverge). Everything that fixes which trials belong
to the store (joints, sample period, reference, plant) is read-only.
"""

from __future__ import annotations

from ilc_formats.parameter_table import FROM_NODE, ParameterSpec, ParameterTable, ParameterType
from ilc_ros.node_main import executor_parameters

from ilc_core.learning.envelope import EnvelopeAction
from ilc_core.learning.guard import GuardSettings
from ilc_core.scenario.law_spec import FLOOR_PARAMETERS

NODE_NAME = "ilc_learner"
_GUARD = GuardSettings()
P = ParameterSpec

LEARNER_PARAMETERS = ParameterTable(NODE_NAME, [
    P("store.directory", FROM_NODE, "the memory store: every trial's memory, report and "
      "provenance (absolute once resolved; ./ilc_learner_store unless given)",
      type=ParameterType.STRING),
    P("trial.directory", FROM_NODE, "where the trial bags are: a bag path announced or asked for "
      "outside it is refused (absolute once resolved; ./ilc_trials, the controller's default, "
      "unless given)", type=ParameterType.STRING),
    P("trial.watch", False, "also learn from every complete bag that appears in trial.directory, "
      "in trial order (bags a user records with ros2 bag record)"),
    P("trial.watch_period", 1.0, "s of wall time between looks at trial.directory", minimum=0.05,
      maximum=3600.0),
    P("retention.keep_last", 0, "keep the memories learned for the last N trials (and the memory "
      "in force and the best one, always); 0: keep every memory and bag", minimum=0,
      maximum=1_000_000),
    P("retention.keep_every", 0, "with retention.keep_last: also keep the memory (and bag) of "
      "every trial whose index is a multiple of this; 0: none", minimum=0, maximum=1_000_000),
    P("retention.prune_bags", False, "with retention.keep_last: also delete the trial bags "
      "(inside trial.directory, already learned from) of the trials whose memories go"),
    P("trial.require_digest", False, "refuse a bag without the ILC writers' digest (ilc.digest "
      "in metadata.yaml: a user's own recording) instead of learning from it with an 'unverified "
      "bag' note; a sealed bag whose digest does not match, or an MCAP whose CRCs do not, is "
      "always refused"),
    P("service.wait_timeout", 30.0, "s a get_next_memory request for trial k waits for trial k-1 "
      "to be learned (announced, or about to be) before it is answered with the memory in force, "
      "saying so", minimum=0.0, maximum=3600.0),
    P("guard.growth_tolerance", _GUARD.growth_tolerance, "an error norm above the best one times "
      "this counts as growth", minimum=1.0, maximum=100.0, read_only=False),
    P("guard.growth_trials", _GUARD.growth_trials, "growing trials in a row before the guard "
      "rolls back to the best memory", minimum=1, maximum=1000, read_only=False),
    P("guard.growth_spreads", _GUARD.growth_spreads, "once the noise floor is measured, a rise "
      "is growth only when it is also above the best memory's error norm by more than this many "
      "measured non-repeating spreads (the standard deviation of one trial's error norm that "
      "the non-repeating part causes); 0 = off", minimum=0.0, maximum=1000.0, read_only=False),
    P("guard.narrowing_factor", _GUARD.narrowing_factor, "each narrowing multiplies the learning "
      "bandwidth by this", minimum=0.01, maximum=0.99, read_only=False),
    P("guard.max_narrowings", _GUARD.max_narrowings, "narrowings at most", minimum=0, maximum=60,
      read_only=False),
    P("guard.max_rollbacks", _GUARD.max_rollbacks, "rollbacks before learning stops at the best "
      "memory", minimum=0, maximum=1000, read_only=False),
    P("guard.allow_may_diverge", _GUARD.allow_may_diverge, "apply an update whose certificate "
      "says may_diverge (for experiments: the guard then only watches the error)",
      read_only=False),
    P("guard.lifted_max_samples", _GUARD.lifted_max_samples, "the longest trial whose lifted "
      "(finite-trial) test certifies each law the learner may apply; the frequency test is "
      "always computed. Longer trials take seconds per law: ilc analyze gives them at full length",
      minimum=0, maximum=10_000_000),
    P("guard.max_abs", FROM_NODE, "safety envelope: the largest |memory| per joint, in the "
      "memory's unit (N m, or rad for a position-reference memory), one value or one per joint; "
      "0: no limit. Unless given: the scenario's controller.effort_limit for an effort memory "
      "(ilc run gives the controller's), else none", type=ParameterType.NUMBER_OR_LIST,
      minimum=0.0, unbounded=True, read_only=False),
    P("guard.max_rate", 0.0, "safety envelope: the largest |d memory/dt| per joint, unit/s, one "
      "value or one per joint; 0: no limit", type=ParameterType.NUMBER_OR_LIST, minimum=0.0,
      unbounded=True, read_only=False),
    P("guard.max_change", 0.0, "safety envelope: the largest change per joint from the memory "
      "played last, ||v_k+1 - v_k||_inf, one value or one per joint; 0: no limit",
      type=ParameterType.NUMBER_OR_LIST, minimum=0.0, unbounded=True, read_only=False),
    P("guard.envelope_action", _GUARD.envelope_action.value, "a memory learned outside the "
      "safety envelope: hold (the memory in force stays) or clip (served clipped into it); the "
      "report says which limits it exceeded", choices=[action.value for action in EnvelopeAction],
      read_only=False),
    P("diagnostics_period", 1.0, "s of wall time between /diagnostics messages", minimum=0.1,
      maximum=3600.0),
    *executor_parameters(),
])

GUARD_KEYS = {"guard.growth_tolerance": "growth_tolerance", "guard.growth_trials": "growth_trials",
              "guard.growth_spreads": "growth_spreads",
              "guard.narrowing_factor": "narrowing_factor",
              "guard.max_narrowings": "max_narrowings", "guard.max_rollbacks": "max_rollbacks",
              "guard.allow_may_diverge": "allow_may_diverge",
              "guard.lifted_max_samples": "lifted_max_samples", "guard.max_abs": "max_abs",
              "guard.max_rate": "max_rate", "guard.max_change": "max_change",
              "guard.envelope_action": "envelope_action"}
# Scenario parameters a user may change between trials (the law and its filters); the rest fix
# which trials belong to the store and are read-only.
SETTABLE_SCENARIO_PREFIXES = ("law.",)
SCENARIO_DESCRIPTION = "scenario parameter, as in the scenario files (see ilc_core.scenario)"


def guard_settings(values) -> GuardSettings:
    """The guard of the values in force (guard.max_abs absent: the scenario's default)."""
    return GuardSettings(**{field: values[key] for key, field in GUARD_KEYS.items()
                            if key in values})


# floor.* (how the law approaches the noise floor) described and bounded as ilc simulate checks it
FLOOR_SPECS = {spec.name: spec for spec in FLOOR_PARAMETERS}


def scenario_parameter(name: str, value) -> ParameterSpec:
    """A table entry for a scenario parameter the node was given (typed by its value)."""
    if name in FLOOR_SPECS:
        spec = FLOOR_SPECS[name]
        # typed by the value as every scenario parameter (a whole number for a double is what
        # the scenario files may hold), with the key's description and constraints
        return ParameterSpec(name, value, f"{spec.description} ({SCENARIO_DESCRIPTION})",
                             choices=spec.choices, minimum=spec.minimum, maximum=spec.maximum)
    settable = name.startswith(SETTABLE_SCENARIO_PREFIXES)
    return ParameterSpec(name, value,
                         SCENARIO_DESCRIPTION + ("; settable at run time" if settable else ""),
                         read_only=not settable)
