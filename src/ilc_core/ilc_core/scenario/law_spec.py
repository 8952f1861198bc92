"""Update laws from parameters (``law.type`` and its keys).

    de_luca_paesano_ulivi  alpha, beta (filter sections)        v+ = alpha[u'] + beta[v]
    kavli                  learning_filter, memory_filter       u+ = B[u] + L[e]
    reference_learning     alpha, beta                          mu+ = alpha[e] + beta[mu]
    arimoto                p_gain, d_gain, i_gain, output       u+ = u + Gp e + Gd e'
    oh_bien_suh            initial_A | initial_A_model, initial_B | initial_B_model,
                           initial_covariance, forgetting, regression, forgetting_form
    norm_optimal           model (a certificate model name), q_weight, r_weight (per joint;
                           default relative_r q ||G||_inf^2), relative_r, solver
    norm_optimal_constrained  model, q_weight, r_weight, relative_r (as norm_optimal, banded),
                           max_abs (|u| bound), max_change (|u+ - u| bound), per joint,
                           absent: unbounded; each trial's step optimised within them
    model_inverse          model (a certificate model name), beta, learning
    norm_optimal_coupled   model (linearised_modeled | linearised_true: the two-link loop
                           linearised along the reference, MIMO), coupling (coupled |
                           per_joint: G_ii only), q_weight, r_weight (per joint; default
                           relative_r q ||G||_2^2), relative_r

Whatever the law, ``floor.*`` (``FLOOR_PARAMETERS``) chooses how it approaches the noise floor
(``laws.floor_reaching``): ``floor.strategy`` fixed_gain (default: the law as configured, bit for
bit), decreasing_gain, average or stop_at_floor, and the strategy's schedule. The same keys in a
scenario file (``ilc simulate``) and in the learner's parameters.
"""

from __future__ import annotations

import numpy as np

from ilc_core import laws
from ilc_core.laws.floor_reaching import FloorSettings, FloorStrategy, floor_reaching
from ilc_core.models.two_link_linearised import linearise_loop
from ilc_formats.parameter_files import ParameterError, Parameters
from ilc_formats.parameter_table import ParameterSpec, ParameterType
from ilc_core.scenario.filter_spec import build_filters
from ilc_core.scenario.plant_spec import PlantSetup

LAW_TYPES = tuple(sorted(laws.LAWS))
_FLOOR = FloorSettings()
# floor.* once, for the scenario files and the learner's descriptors (name: FloorSettings field)
FLOOR_PARAMETERS = (
    ParameterSpec("floor.strategy", _FLOOR.strategy.value,
                  "how the law approaches the noise floor: fixed_gain (the law as configured), "
                  "decreasing_gain (at the floor, the update's change times "
                  "1/(1 + j/floor.gain_decay_trials) after j trials there), average (at the "
                  "floor, learn once from the average of floor.average_trials trials played at "
                  "one memory) or stop_at_floor (hold the memory at the floor, learn again above "
                  "it)", choices=[strategy.value for strategy in FloorStrategy]),
    ParameterSpec("floor.settle_trials", _FLOOR.settle_trials, "trials after a (re)start the "
                  "floor estimate ignores (the memory still moving)", minimum=0, maximum=10_000),
    ParameterSpec("floor.window", _FLOOR.window, "the last trials the floor estimate rests on",
                  minimum=2, maximum=10_000),
    ParameterSpec("floor.confirm_trials", _FLOOR.confirm_trials, "trials in a row at the floor "
                  "(within its uncertainty) before it counts as reached", minimum=1,
                  maximum=10_000),
    ParameterSpec("floor.resume_trials", _FLOOR.resume_trials, "trials in a row above the "
                  "floor's upper bound before it counts as left: the law learns at its full gain "
                  "again", minimum=1, maximum=10_000),
    ParameterSpec("floor.gain_decay_trials", _FLOOR.gain_decay_trials, "decreasing_gain: the "
                  "trials at the floor over which the gain halves, gamma_j = 1/(1 + j/this)",
                  type=ParameterType.DOUBLE, minimum=1e-3, maximum=1e6),
    ParameterSpec("floor.average_trials", _FLOOR.average_trials, "average: the trials at one "
                  "memory averaged before each update", minimum=2, maximum=10_000),
)


def _filters(section: Parameters, name: str, plant: PlantSetup, default=None):
    if not section.has(name):
        if default is None:
            raise ParameterError(f"{section.source}: parameter group {section.prefix}.{name} is "
                                 "required")
        return default
    return build_filters(section.section(name), plant.joint_names, plant.sample_period,
                         plant.ar_models)


def _gains(section: Parameters, name: str, plant: PlantSetup):
    values = section.per_joint(name, len(plant.joint_names), 0.0)
    return dict(zip(plant.joint_names, values))


def _weights(section: Parameters, name: str, plant: PlantSetup, default):
    """A norm-optimal weight: one number, or one per joint (a mapping by joint name); absent:
    ``default`` (None: the law's default rule)."""
    if not section.has(name):
        return default
    values = section.per_joint(name, len(plant.joint_names))
    if any(value < 0 for value in values):
        raise ParameterError(f"{section.source}: {section.prefix}.{name} must be >= 0")
    if len(set(values)) == 1:
        return values[0]
    return dict(zip(plant.joint_names, values))


def _limits(section: Parameters, name: str, plant: PlantSetup):
    """A constrained law's bound: one number, or one per joint (a mapping by joint name), each
    > 0; absent: None (unbounded)."""
    if not section.has(name):
        return None
    values = section.per_joint(name, len(plant.joint_names))
    if any(not value > 0 for value in values):
        raise ParameterError(f"{section.source}: {section.prefix}.{name} must be > 0")
    if len(set(values)) == 1:
        return values[0]
    return dict(zip(plant.joint_names, values))


def _certificate_model(section: Parameters, plant: PlantSetup) -> dict:
    if plant.certificate_models is None:
        raise ParameterError(f"{section.source}: law {section.string('type')!r} needs a linear "
                             "plant model, which this plant.model does not provide")
    joint_models = {}
    for joint, models in plant.certificate_models.items():
        name = section.string("model", next(iter(models)))
        if name not in models:
            raise ParameterError(f"{section.source}: {section.prefix}.model {name!r} is not one "
                                 f"of {sorted(models)}")
        joint_models[joint] = models[name]
    return joint_models


def _linearised_model(section: Parameters, parameters: Parameters, plant: PlantSetup):
    """norm_optimal_coupled's G: the two-link loop (its PD, hold, integrator) linearised along
    the reference, with the modelled arm (what a controller knows) or the true one."""
    loop = plant.loop
    if plant.arms is None or loop.injection != "effort":
        raise ParameterError(f"{section.source}: law norm_optimal_coupled has a model of the "
                             "two-link arm (plant.model two_link_1988, effort injection) only")
    which = section.string("model", "linearised_modeled",
                           choices=("linearised_modeled", "linearised_true"))
    arm = plant.arms["true" if which == "linearised_true" else "modeled"]
    return linearise_loop(loop, plant.reference, arm, description=which)


def _matrix(section: Parameters, name: str, shape) -> np.ndarray:
    values = section.numbers(name)
    if len(values) != int(np.prod(shape)):
        raise ParameterError(f"{section.source}: {section.prefix}.{name} needs "
                             f"{int(np.prod(shape))} values (a {shape[0]} x {shape[1]} matrix, "
                             f"row by row), got {len(values)}")
    return np.asarray(values).reshape(shape)


def _oh_bien_suh(parameters: Parameters, plant: PlantSetup) -> laws.OhBienSuh:
    section = parameters.section("law")
    m = len(plant.joint_names)
    n = 2 * m
    if section.has("initial_B"):
        initial_b = _matrix(section, "initial_B", (n, m))
    else:
        which = section.string("initial_B_model", choices=("modeled_inverse_inertia",))
        if plant.input_matrix is None:
            raise ParameterError(f"{section.source}: {section.prefix}.initial_B_model needs a "
                                 "plant with an inertia model")
        initial_b = plant.input_matrix({"modeled_inverse_inertia": "modeled"}[which])
    if section.has("initial_A"):
        initial_a = _matrix(section, "initial_A", (n, n))
    else:
        model = section.string("initial_A_model", choices=("double_integrator", "pd_closed_loop"))
        initial_a = np.block([[np.zeros((m, m)), np.eye(m)], [np.zeros((m, m)), np.zeros((m, m))]])
        if model == "pd_closed_loop":
            # The double integrator closed by the controller's joint PD (controller.kp, kd; none,
            # as in the paper's tau = tau^N + u: the double integrator):
            # q'' = D^-1 (u - Kp q - Kd q'), D^-1 from the initial B along the reference, so that
            # the first update inverts the loop the robot really has, not the bare arm (on a PD
            # loop that would contract only by |w|).
            controller = parameters.section("controller")
            kp = np.diag(controller.per_joint("kp", m, 0.0))
            kd = np.diag(controller.per_joint("kd", m, 0.0))
            inverse_inertia = np.broadcast_to(initial_b,
                                              (plant.reference.n_samples, n, m))[:, m:, :]
            initial_a = np.broadcast_to(initial_a, (plant.reference.n_samples, n, n)).copy()
            initial_a[:, m:, :m] = -inverse_inertia @ kp
            initial_a[:, m:, m:] = -inverse_inertia @ kd
    return laws.OhBienSuh(initial_a, initial_b,
                          section.number("initial_covariance", 1e4, strictly_positive=True),
                          section.per_joint("forgetting", n, 1.0),
                          regression=section.string("regression", "absolute"),
                          forgetting_form=section.string("forgetting_form", "paper"))


def floor_settings(parameters: Parameters) -> FloorSettings:
    """``floor.*`` as settings (every key checked as the learner's descriptor checks it; an
    unknown floor key refused, so a typo does not silently leave the fixed gain on)."""
    specs = {spec.name: spec for spec in FLOOR_PARAMETERS}
    unknown = parameters.section("floor").unused([spec.name.split(".", 1)[1]
                                                  for spec in FLOOR_PARAMETERS])
    if unknown:
        raise ParameterError(f"{parameters.source}: unknown parameter(s) {unknown}; floor.* "
                             f"has {sorted(specs)}")
    values = {name.split(".", 1)[1]: spec.check(parameters.raw(name, spec.default),
                                                parameters.source)
              for name, spec in specs.items()}
    values["strategy"] = FloorStrategy(values["strategy"])
    return FloorSettings(**values)


def build_law(parameters: Parameters, plant: PlantSetup) -> laws.UpdateLaw:
    """The law as configured (``law.*``), approaching the floor as ``floor.*`` says."""
    return floor_reaching(_configured_law(parameters, plant), floor_settings(parameters))


def _configured_law(parameters: Parameters, plant: PlantSetup) -> laws.UpdateLaw:
    section = parameters.section("law")
    kind = section.string("type", choices=LAW_TYPES)
    injection = plant.loop.injection
    if kind == "de_luca_paesano_ulivi":
        law = laws.FilterPairLaw.de_luca_paesano_ulivi(_filters(section, "alpha", plant),
                                                       _filters(section, "beta", plant, 1.0))
    elif kind == "reference_learning":
        law = laws.FilterPairLaw.reference_learning(_filters(section, "alpha", plant),
                                                    _filters(section, "beta", plant, 1.0))
    elif kind == "kavli":
        law = laws.FilterPairLaw.kavli(_filters(section, "learning_filter", plant),
                                       _filters(section, "memory_filter", plant, 1.0),
                                       injection=injection)
    elif kind == "arimoto":
        law = laws.Arimoto(_gains(section, "p_gain", plant), _gains(section, "d_gain", plant),
                           _gains(section, "i_gain", plant),
                           output=section.string("output", "position",
                                                 choices=("position", "velocity")),
                           injection=injection)
    elif kind == "oh_bien_suh":
        law = _oh_bien_suh(parameters, plant)
    elif kind == "norm_optimal":
        law = laws.NormOptimal(_certificate_model(section, plant),
                               _weights(section, "q_weight", plant, 1.0),
                               _weights(section, "r_weight", plant, None), injection=injection,
                               solver=section.string("solver", "auto",
                                                     choices=("auto", "banded", "dense")),
                               relative_r=section.number("relative_r", 0.01,
                                                         strictly_positive=True))
    elif kind == "norm_optimal_constrained":
        if section.has("max_rate"):
            # a safety bound silently ignored would be worse than none
            raise ParameterError(f"{section.source}: {section.prefix}.max_rate is not offered: "
                                 "the rate-bounded step's solver does not converge on long "
                                 "trials (laws/norm_optimal_rate.py); the learner's envelope "
                                 "guard.max_rate holds or clips a memory over a rate instead")
        law = laws.NormOptimalConstrained(_certificate_model(section, plant),
                                          _weights(section, "q_weight", plant, 1.0),
                                          _weights(section, "r_weight", plant, None),
                                          max_abs=_limits(section, "max_abs", plant),
                                          max_change=_limits(section, "max_change", plant),
                                          injection=injection,
                                          relative_r=section.number("relative_r", 0.01,
                                                                    strictly_positive=True))
    elif kind == "norm_optimal_coupled":
        law = laws.NormOptimalCoupled(_linearised_model(section, parameters, plant),
                                      _weights(section, "q_weight", plant, 1.0),
                                      _weights(section, "r_weight", plant, None),
                                      coupling=section.string("coupling", "coupled",
                                                              choices=("coupled", "per_joint")),
                                      relative_r=section.number("relative_r", 0.01,
                                                                strictly_positive=True),
                                      injection=injection)
    else:
        law = laws.ModelInverse(_certificate_model(section, plant),
                                _filters(section, "beta", plant, 1.0),
                                learning=section.string("learning", "inverse"))
    if law.injection != injection:
        raise ParameterError(f"{parameters.source}: law {kind!r} injects its memory as "
                             f"{law.injection!r}, but the plant's loop takes it as {injection!r} "
                             "(see controller.injection)")
    return law
