"""Plants, feedback loops and references from parameters.

``plant.model`` picks one of the papers' plants; its numbers (Table 1 of 1989,
Kavli's AR models, (16)-(19) of the elastic-joint paper, Table I of 1988) are
parameters, so a scenario file shows every number it uses. A PlantSetup holds
what the two commands need: the closed loop and reference that ``ilc
simulate`` runs, and the linear models the certificate of ``ilc analyze``
evaluates (per joint, possibly a set of models).
"""

from __future__ import annotations

import dataclasses
from typing import Callable, Dict, Optional

import numpy as np

from ilc_core import systems, trajectories
from ilc_core.control import JointPD, MotorPD
from ilc_core.laws import ar_model
from ilc_core.models.arm_1989 import Arm1989, Arm1989Parameters
from ilc_core.models.elastic_1992 import ElasticArm1992, ElasticArm1992Parameters
from ilc_core.models.kavli_servo import KavliServo
from ilc_core.models.ltv_1988 import LTV1988
from ilc_core.models.transmission import TransmissionChain
from ilc_core.models.two_link_1988 import TwoLink1988Parameters, TwoLinkArm1988
from ilc_core.scenario.identified_spec import MODEL_NAME, identified_from_parameters
from ilc_core.scenario.reference_spec import REFERENCES, build_reference
from ilc_core.simulation import Arm1989Loop, ElasticArmLoop, KavliLoop, TorqueLoop
from ilc_core.trial import ILCInputError
from ilc_formats.parameter_files import ParameterError, Parameters
from ilc_formats.trial_noise import NoiseSpec

PLANT_MODELS = ("geared_arm_1989", "kavli_ar4_servo", "elastic_arm_1992", "two_link_1988",
                "ltv_1988")
REFERENCE_TYPES = tuple(REFERENCES)  # reference_spec's registry, keyed by reference.type
# the plants whose loops apply noise.* (measured_loop): a PD on measured joint states
NOISE_PLANTS = ("geared_arm_1989", "two_link_1988")
# older keys that are one part of noise.*: giving both is refused
_NOISE_COUNTERPARTS = (("plant.initial_jitter", "start_std"),
                       ("plant.quantisation.position", "position_resolution"),
                       ("plant.quantisation.velocity", "velocity_resolution"))


@dataclasses.dataclass
class PlantSetup:
    joint_names: tuple
    sample_period: float
    loop: object
    reference: trajectories.Reference
    # {joint: {model name: linear model}} for the frequency certificate; None when the
    # plant is time-varying or multivariable (then ``input_matrix`` serves the time-domain test).
    certificate_models: Optional[Dict[str, Dict[str, object]]] = None
    ar_models: Optional[Callable[[str], list]] = None
    # B(t) of x' = A(t) x + B(t) u on the reference, x = [q; q'], shape (n_samples, 2 m, m)
    input_matrix: Optional[Callable[[str], np.ndarray]] = None
    unit: str = "rad"
    # an IdentifiedLoop (plant.identified): the certificate's model
    identified: Optional[object] = None
    # the non-repeating parts the loop applies (noise.*); None when the scenario has none
    noise: Optional[NoiseSpec] = None
    # the two-link arms by role ('true': the simulated one, 'modeled': what the controller
    # knows), for laws that linearise them (norm_optimal_coupled); None for other plants
    arms: Optional[Dict[str, object]] = None


def _joint_names(parameters: Parameters, default) -> tuple:
    names = tuple(parameters.strings("joints", list(default)))
    if len(set(names)) != len(names) or not names:
        raise ParameterError(f"{parameters.source}: 'joints' must be distinct names, got "
                             f"{list(names)}")
    return names


def noise_spec(p: Parameters, names: tuple) -> Optional[NoiseSpec]:
    """``noise.*`` (ilc_formats.trial_noise): None when absent or all zero; its per-joint lists
    checked against the joints; an older key given with its noise.* counterpart refused."""
    flat = p.section("noise").as_dict()
    try:
        spec = NoiseSpec.from_flat(flat)
        spec.for_trial(0, names)
    except ILCInputError as error:
        raise ParameterError(f"{p.source}: {error}") from None
    for old, new in _NOISE_COUNTERPARTS:
        if p.raw(old, 0.0) and getattr(spec, new) and any(np.atleast_1d(getattr(spec, new))):
            raise ParameterError(f"{p.source}: {old} and noise.{new} both given; they are the "
                                 f"same effect: give noise.{new} only")
    return spec if spec.enabled else None


def _optional_per_joint(section: Parameters, name: str, n: int):
    return tuple(section.per_joint(name, n)) if section.has(name) else None


def transmission_modes(section: Parameters) -> TransmissionChain:
    """``<section>.unmodelled_modes.frequency_hz`` and ``.damping``: two flat lists of equal length
    (ROS parameters hold no nested lists), one transmission mode per pair; none when absent."""
    modes = section.section("unmodelled_modes")
    frequencies, dampings = modes.numbers("frequency_hz", []), modes.numbers("damping", [])
    try:
        return TransmissionChain.from_lists(frequencies, dampings)
    except ILCInputError as error:
        raise ParameterError(f"{section.source}: {modes.prefix}: {error}") from None


def _refuse_modes(p: Parameters, plant_model: str) -> None:
    """The modes sit between a commanded and an acting torque inside a joint's loop: refused
    (not ignored) on plants whose models have no such torque."""
    for section in ("plant", "certificate"):
        if transmission_modes(p.section(section)):
            raise ParameterError(f"{p.source}: {section}.unmodelled_modes is defined for "
                                 "plant.model geared_arm_1989 (a torque between its PD and the "
                                 f"joint); {plant_model} has none")


def _perturbed(nominal: Arm1989Parameters, section: Parameters) -> Arm1989Parameters:
    """The simulated arm of ``plant.perturbation.inertia_scale`` / ``damping_scale`` (per joint,
    default 1): the true arm differs from the stated one, and only the simulation knows by how much
    (the certificate's models and every design stay with the stated J and D, as on a real
    robot)."""
    n = len(nominal.joint_names)
    inertia = np.asarray(section.per_joint("inertia_scale", n, 1.0))
    damping = np.asarray(section.per_joint("damping_scale", n, 1.0))
    if np.any(inertia <= 0.0) or np.any(damping <= 0.0):
        raise ParameterError(f"{section.source}: {section.prefix}.inertia_scale and damping_scale "
                             f"must be > 0, got {inertia.tolist()} and {damping.tolist()}")
    return dataclasses.replace(nominal, inertia=tuple((inertia * nominal.inertia).tolist()),
                               damping=tuple((damping * nominal.damping).tolist()))


def _geared_arm_1989(p: Parameters) -> PlantSetup:
    plant, controller = p.section("plant"), p.section("controller")
    names = _joint_names(p, ("joint2", "joint3"))
    n = len(names)
    period = p.number("sample_period", 400e-6, strictly_positive=True)
    if controller.has("kp"):  # torque gains given directly, N m/rad
        kp, kd, torque_constant = (controller.per_joint("kp", n), controller.per_joint("kd", n),
                                   [1.0] * n)
    else:  # Table 1: current gains (A/rad) times the motor torque constant (N m/A)
        kp, kd = controller.per_joint("kp_amp", n), controller.per_joint("kd_amp", n)
        torque_constant = controller.per_joint("torque_constant", n)
    resolution = plant.section("quantisation")
    try:
        nominal = Arm1989Parameters(
            joint_names=names, inertia=tuple(plant.per_joint("inertia", n)),
            damping=tuple(plant.per_joint("damping", n)), kp_amp=tuple(kp), kd_amp=tuple(kd),
            torque_constant=tuple(torque_constant), sample_period=period,
            residual_gravity=tuple(plant.per_joint("residual_gravity", n, 0.0)),
            coulomb_friction=tuple(plant.per_joint("coulomb_friction", n, 0.0)),
            static_friction=tuple(plant.per_joint("static_friction", n, 0.0)),
            position_resolution=resolution.number("position", 0.0, minimum=0.0) or None,
            velocity_resolution=resolution.number("velocity", 0.0, minimum=0.0) or None,
            effort_limit=_optional_per_joint(controller, "effort_limit", n),
            transmission=transmission_modes(plant))
        arm = Arm1989(nominal)
        simulated = Arm1989(_perturbed(nominal, plant.section("perturbation")))
        noise = noise_spec(p, names)
        loop = Arm1989Loop(simulated,
                           feedback_timing=controller.string("feedback_timing", "sampled"),
                           initial_jitter=plant.number("initial_jitter", 0.0, minimum=0.0),
                           noise=noise)
    except ILCInputError as error:
        raise ParameterError(f"{p.source}: {error}") from None
    delay = p.number("certificate.unmodelled_delay", 0.0, minimum=0.0)
    modes = transmission_modes(p.section("certificate"))
    # The certificate's P is the loop the learned signal responds to. De Luca-Paesano-Ulivi learn
    # from the feedback effort u', which responds to an effort memory v as -w v (w: eq. 16);
    # Kavli's law and norm-optimal learn from the position error, which responds to an effort
    # memory through the loop from a feedforward effort to the position,
    # 1 / (J s^2 + (D + K_D) s + K_P).
    effort_input = p.string("law.type", "") in ("kavli", "norm_optimal",
                                                "norm_optimal_constrained")
    if effort_input and modes.modes:
        raise ParameterError(f"{p.source}: certificate.unmodelled_modes are defined for the loop "
                             "from the position reference (law.type de_luca_paesano_ulivi), not "
                             "for a law on the position error (kavli, norm_optimal)")
    models = {}
    for index, joint in enumerate(names):
        num, den = arm.closed_loop_transfer(index)
        if effort_input:
            num = np.array([1.0])
        models[joint] = {"nominal": systems.TransferFunction(num, den)}
        if delay > 0.0:
            models[joint][f"nominal with {delay * 1e3:g} ms delay"] = systems.TransferFunction(
                num, den, lead=-delay)
        for mode in modes.modes:  # each mode one more member of the model set, inside the PD loop
            models[joint][f"nominal with {mode.describe()}"] = systems.TransferFunction(
                *arm.closed_loop_transfer(index, transmission=TransmissionChain((mode,))))
    return PlantSetup(names, period, loop, build_reference(p.section("reference"), names, period),
                      models, noise=noise)


def _coefficients(section: Parameters, name: str, count: int, what: str) -> list:
    """A fixed-length list of numbers that is not one per joint (Parameters.numbers would say
    so)."""
    values = section.numbers(name)
    if len(values) != count:
        raise ParameterError(f"{section.source}: parameter '{section.prefix}.{name}' needs "
                             f"{count} values ({what}), got {len(values)}")
    return values


def _delay_samples(section: Parameters, name: str, period: float) -> int:
    seconds = section.number(name, 0.0, minimum=0.0)
    samples = int(round(seconds / period))
    if abs(samples * period - seconds) > 1e-9 * max(1.0, seconds):
        raise ParameterError(f"{section.source}: {section.prefix}.{name} = {seconds} s is not a "
                             f"whole number of {period} s samples")
    return samples


def _kavli_ar4_servo(p: Parameters) -> PlantSetup:
    plant = p.section("plant")
    names = _joint_names(p, ("axis1",))
    if len(names) != 1:
        raise ParameterError(f"{p.source}: the Kavli servo is one axis, got joints {list(names)}")
    period = p.number("sample_period", 0.01, strictly_positive=True)
    model_names = plant.strings("models")
    if not model_names:
        raise ParameterError(f"{p.source}: parameter 'plant.models' is empty: name at least one "
                             "AR model (its coefficients in plant.ar.<name>)")
    coefficients = {name: _coefficients(plant, f"ar.{name}", 5, "a0 .. a4 of the AR(4) model")
                    for name in model_names}

    def lookup(name: str) -> list:
        if name not in coefficients:
            raise ParameterError(f"{p.source}: no AR model {name!r} in plant.models {model_names}")
        return coefficients[name]

    simulated = plant.string("simulated_model", model_names[0], choices=model_names)
    servo = KavliServo(coefficients=coefficients[simulated], sample_period=period,
                       joint_name=names[0])
    program_period = plant.number("program_period", 0.0, minimum=0.0) or None
    loop = KavliLoop(servo, program_period, plant.number("noise_std", 0.0, minimum=0.0),
                     _delay_samples(plant, "unmodelled_delay", period))
    models = {names[0]: {name: ar_model(coefficients[name], period) for name in model_names}}
    delay = _delay_samples(p.section("certificate"), "unmodelled_delay", period)
    if delay:
        for name in model_names:
            nominal = models[names[0]][name]
            models[names[0]][f"{name} with {delay * period * 1e3:g} ms delay"] = \
                systems.DiscreteTransferFunction(nominal.num, nominal.den, period,
                                                 shift=nominal.shift - delay)
    return PlantSetup(names, period, loop, build_reference(p.section("reference"), names, period),
                      models, ar_models=lookup, unit="resolver units")


def _elastic_arm_1992(p: Parameters) -> PlantSetup:
    plant, controller, simulation = (p.section("plant"), p.section("controller"),
                                     p.section("simulation"))
    names = _joint_names(p, ("link1", "link2"))
    if len(names) != 2:
        raise ParameterError(f"{p.source}: the elastic-joint arm has two links, got joints "
                             f"{list(names)}")
    period = p.number("sample_period", 0.0025, strictly_positive=True)
    arm = ElasticArm1992(ElasticArm1992Parameters(
        a=tuple(_coefficients(plant, "a", 8, "the dynamic coefficients a1 .. a8")),
        stiffness=tuple(plant.numbers("stiffness", length=2)),
        kp=tuple(controller.numbers("kp", length=2)), kd=tuple(controller.numbers("kd", length=2)),
        sample_period=period, gravity_scale=plant.number("gravity_scale", 1.0, minimum=0.0),
        joint_names=names))
    # controller.servo: paper, the motor PD (2)-(3) (gravity terms, -K_D thetadot); or
    # position_servo, a plain position servo on the motors as a joint_trajectory_controller's arm
    # runs it (the simulator's stand-in): u = K_P (v - theta) + K_D (vdot - thetadot), no model
    servo = controller.string("servo", "paper", choices=("paper", "position_servo"))
    plain = servo == "position_servo"
    point = tuple(plant.numbers("linearisation_point", [0.0, 0.0], length=2))
    if plain and any(point):
        raise ParameterError(f"{p.source}: controller.servo position_servo is linearised at "
                             "q = 0 only (where the paper's gravity terms vanish), got "
                             f"plant.linearisation_point {list(point)}")
    pd = (MotorPD(arm.parameters.kp, arm.parameters.kd, arm.stiffness,
                  lambda q: np.zeros(2), joint_names=names) if plain else None)
    loop = ElasticArmLoop(arm, pd=pd,
                          injection=controller.string("injection", "position_reference"),
                          integrator=simulation.string("integrator", "rk2",
                                                       choices=("rk2", "rk4")),
                          substeps=simulation.integer("substeps", 1, minimum=1),
                          initial_deformation=plant.boolean("initial_deformation", False),
                          velocity_feedforward=plain)
    linearisation = arm.linearise(point)
    models = {}
    for j, (joint, (num, den)) in enumerate(zip(names, linearisation.diagonal_transfers())):
        if plain:  # the reference also drives the damping: (K_D s + K_P) / K_P times w_jj
            num = np.polymul(num, [arm.parameters.kd[j] / arm.parameters.kp[j], 1.0])
        models[joint] = {"linearised": systems.TransferFunction(num, den)}
    return PlantSetup(names, period, loop, build_reference(p.section("reference"), names, period),
                      models)


def _two_link_parameters(section: Parameters,
                         default: TwoLink1988Parameters) -> TwoLink1988Parameters:
    return TwoLink1988Parameters(
        mass1=section.number("mass1", default.mass1, strictly_positive=True),
        mass2=section.number("mass2", default.mass2, strictly_positive=True),
        length=section.number("length", default.length, strictly_positive=True),
        gravity=section.number("gravity", default.gravity, minimum=0.0))


def _state_input_matrix(inverse_inertia: np.ndarray) -> np.ndarray:
    """B(t) = [0; D^-1(theta(t))] of x = [theta; theta'], shape (n_samples, 4, 2)."""
    n_samples, m, _ = inverse_inertia.shape
    matrix = np.zeros((n_samples, 2 * m, m))
    matrix[:, m:, :] = inverse_inertia
    return matrix


def _two_link_1988(p: Parameters) -> PlantSetup:
    plant, controller, simulation = (p.section("plant"), p.section("controller"),
                                     p.section("simulation"))
    names = _joint_names(p, ("joint1", "joint2"))
    period = p.number("sample_period", 0.001, strictly_positive=True)
    coriolis = plant.string("coriolis", "derived", choices=("derived", "as_printed"))
    true_arm = TwoLinkArm1988(_two_link_parameters(plant.section("true_arm"),
                                                   TwoLink1988Parameters()), coriolis)
    modeled_arm = TwoLinkArm1988(_two_link_parameters(plant.section("modeled_arm"),
                                                      TwoLink1988Parameters()), coriolis)
    nominal_kind = controller.string("nominal_torque", "modeled",
                                     choices=("modeled", "true", "none"))
    nominal_arm = {"modeled": modeled_arm, "true": true_arm, "none": None}[nominal_kind]
    nominal = None if nominal_arm is None else (
        lambda reference: nominal_arm.inverse_dynamics(reference.position, reference.velocity,
                                                       reference.acceleration))
    pd = None
    if controller.has("kp"):
        pd = JointPD(controller.per_joint("kp", 2), controller.per_joint("kd", 2),
                     joint_names=names)
    injection = controller.string("injection", "effort",
                                  choices=("effort", "position_reference"))
    noise = noise_spec(p, names)
    try:
        loop = TorqueLoop(true_arm, nominal=nominal, pd=pd,
                          input_hold=simulation.string("input_hold", "foh"),
                          integrator=simulation.string("integrator", "rk4"),
                          substeps=simulation.integer("substeps", 1, minimum=1),
                          sample_period=period, injection=injection, noise=noise)
    except ILCInputError as error:
        raise ParameterError(f"{p.source}: controller.injection {injection}: {error} "
                             "(controller.kp, controller.kd)") from None
    reference = build_reference(p.section("reference"), names, period)
    arms = {"true": true_arm, "modeled": modeled_arm}

    def input_matrix(which: str) -> np.ndarray:
        return _state_input_matrix(arms[which].input_matrix(reference.position))

    models = None
    if injection == "position_reference":
        # The loop a reference memory acts through: the arm closed by the PD (a position servo),
        # mu -> q, per joint with the modelled arm's diagonal inertia at the reference's start
        # (the coupling and gravity left out): (kd s + kp) / (D_jj s^2 + kd s + kp), the PD
        # also fed mu's velocity.
        inertia = modeled_arm.inertia(reference.position[0])
        models = {joint: {"servo_loop": systems.TransferFunction(
            [pd.kd[j], pd.kp[j]], [inertia[j, j], pd.kd[j], pd.kp[j]])}
            for j, joint in enumerate(names)}
    return PlantSetup(names, period, loop, reference, certificate_models=models,
                      input_matrix=input_matrix, noise=noise, arms=arms)


def _ltv_1988(p: Parameters) -> PlantSetup:
    simulation = p.section("simulation")
    period = p.number("sample_period", 0.001, strictly_positive=True)
    plant = LTV1988()
    names = tuple(plant.joint_names)
    loop = TorqueLoop(plant, input_hold=simulation.string("input_hold", "foh"),
                      integrator=simulation.string("integrator", "rk4"), sample_period=period)
    reference = build_reference(p.section("reference"), names, period)

    def input_matrix(which: str) -> np.ndarray:
        return np.broadcast_to(plant.b_matrix(),
                               (reference.n_samples,) + plant.b_matrix().shape).copy()

    return PlantSetup(names, period, loop, reference, input_matrix=input_matrix,
                      unit="state units")


_BUILDERS = {"geared_arm_1989": _geared_arm_1989, "kavli_ar4_servo": _kavli_ar4_servo,
             "elastic_arm_1992": _elastic_arm_1992, "two_link_1988": _two_link_1988,
             "ltv_1988": _ltv_1988}


def build_plant(parameters: Parameters) -> PlantSetup:
    model = parameters.string("plant.model", choices=PLANT_MODELS)
    if model not in NOISE_PLANTS and parameters.section("noise").names():
        raise ParameterError(f"{parameters.source}: noise.* is simulated for plant.model "
                             f"{' and '.join(NOISE_PLANTS)} (a PD on measured joint states), "
                             f"not {model}")
    if model != "geared_arm_1989":
        _refuse_modes(parameters, model)
        if parameters.section("plant.perturbation").names():
            raise ParameterError(f"{parameters.source}: plant.perturbation is defined for "
                                 f"plant.model geared_arm_1989, not {model}")
    setup = _BUILDERS[model](parameters)
    identified = identified_from_parameters(parameters, setup.joint_names, setup.sample_period)
    if identified is not None:
        if setup.certificate_models is None:
            raise ParameterError(f"{parameters.source}: plant.identified is a linear loop per "
                                 f"joint; plant.model {model} is certified in the time domain")
        setup.identified = identified
        setup.certificate_models = {joint: {MODEL_NAME: loop.model()}
                                    for joint, loop in identified.joints.items()}
    return setup
