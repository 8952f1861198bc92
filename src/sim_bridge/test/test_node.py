"""The simulator node in-process, over real topics and services: a stand-in controller in the
same context drives it, one SingleThreadedExecutor spins both, every test on a ROS domain of its
own."""

import math
import queue
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from ilc_msgs.srv import ResetJoints
from rcl_interfaces.msg import Log
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from scipy.integrate import solve_ivp
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool

from ilc_formats.errors import ILCInputError
from ilc_formats.stamps import stamp_to_seconds
from ilc_ros.messages import time_message
from ilc_ros.qos import CLOCK_QOS, COMMAND_QOS, STATE_QOS
from ilc_test_support import wait_until
from sim_bridge.errors import SimulatorInputError
from sim_bridge.simulator_node import SimulatorNode

G, MASS, LENGTH = 9.81, 2.0, 0.5  # Oh, Bien, Suh 1988, Table I
OH_PERIOD = 2.5e-3


def oh_holding_torque(theta):
    """G(theta) of eq. (27): the torque that holds the arm still (angles from the horizontal,
    down +)."""
    c1, c12 = math.cos(theta[0]), math.cos(theta[0] + theta[1])
    return np.array([-1.5 * MASS * G * LENGTH * c1 - 0.5 * MASS * G * LENGTH * c12,
                     -0.5 * MASS * G * LENGTH * c12])


def oh_free_fall(theta0, times):
    """Eq. (27) with zero torque (Lagrangian Coriolis signs), integrated by solve_ivp."""
    def rhs(_, x):
        (t1, t2), (w1, w2) = x[:2], x[2:]
        c2, s2 = math.cos(t2), math.sin(t2)
        inertia = MASS * LENGTH ** 2 * np.array([[5 / 3 + c2, 1 / 3 + c2 / 2],
                                                 [1 / 3 + c2 / 2, 1 / 3]])
        coriolis = MASS * LENGTH ** 2 * s2 * np.array([-0.5 * w2 ** 2 - w1 * w2, 0.5 * w1 ** 2])
        return np.concatenate([[w1, w2], np.linalg.solve(inertia, -coriolis
                                                         - oh_holding_torque((t1, t2)))])
    solution = solve_ivp(rhs, (0.0, times[-1]), [*theta0, 0.0, 0.0], t_eval=times, rtol=1e-11,
                         atol=1e-12)
    return solution.y[:2].T, solution.y[2:].T


class Controller:
    """The other end of the node: reads joint_states and /clock, sends effort_commands, calls
    services."""

    def __init__(self, context, namespace=""):
        self.node = Node("test_controller", context=context, namespace=namespace)
        self.states = queue.Queue()
        self.clock = []
        self.log = []
        self.diagnostics = []
        self._last_stamp = -math.inf
        self.node.create_subscription(JointState, "joint_states", self.states.put, STATE_QOS)
        self.node.create_subscription(Clock, "/clock",
                                      lambda m: self.clock.append(stamp_to_seconds(m.clock)),
                                      CLOCK_QOS)
        self.node.create_subscription(Log, "/rosout", self.log.append, 100)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self.diagnostics.append, 10)
        self.commands = self.node.create_publisher(JointState, "effort_commands", COMMAND_QOS)
        self.reset_client = self.node.create_client(ResetJoints, "sim_bridge/reset")
        self.pause_client = self.node.create_client(SetBool, "sim_bridge/pause")

    def next_state(self, timeout=10.0) -> JointState:
        """The next state not seen before: a lockstep controller answers each stamp once, since the
        waiting state can arrive twice (published at start and again when this subscriber
        matched)."""
        deadline = time.monotonic() + timeout
        while True:
            state = self.states.get(timeout=max(deadline - time.monotonic(), 0.0))
            stamp = stamp_to_seconds(state.header.stamp)
            if stamp > self._last_stamp:
                self._last_stamp = stamp
                return state

    def no_state_within(self, seconds) -> bool:
        try:
            self.states.get(timeout=seconds)
        except queue.Empty:
            return True
        return False

    def send(self, names, efforts, stamp=None):
        message = JointState(name=list(names), effort=[float(e) for e in efforts])
        if stamp is not None:
            message.header.stamp = stamp if not isinstance(stamp, float) else time_message(stamp)
        wait_until(lambda: self.commands.get_subscription_count() > 0,
                   what="the effort_commands subscriber")
        self.commands.publish(message)

    def call(self, client, request, timeout=10.0):
        assert client.wait_for_service(timeout_sec=timeout), f"{client.srv_name} not available"
        future = client.call_async(request)
        wait_until(future.done, timeout, f"{client.srv_name} response")
        return future.result()

    def reset(self, names=(), positions=(), velocities=()):
        """Reset; in lockstep no state is in flight while the controller waits for this answer."""
        while not self.states.empty():
            self.states.get_nowait()
        response = self.call(self.reset_client, ResetJoints.Request(
            joint_names=list(names), positions=[float(p) for p in positions],
            velocities=[float(v) for v in velocities]))
        if response.success:
            self._last_stamp = -math.inf  # the stamps start again
        return response

    def pause(self, paused: bool):
        return self.call(self.pause_client, SetBool.Request(data=paused))


def as_row(state: JointState):
    return np.concatenate([[stamp_to_seconds(state.header.stamp)], state.position, state.velocity,
                           state.effort])


def run_lockstep(controller, law, steps, state=None):
    """Answer each state with law(state) -> (names, efforts), stamped with the state's stamp."""
    state = state or controller.next_state()
    rows = [as_row(state)]
    for _ in range(steps):
        names, efforts = law(state)
        controller.send(names, efforts, state.header.stamp)
        state = controller.next_state()
        rows.append(as_row(state))
    return np.array(rows), state


@pytest.fixture
def rig(ros_context, spin):
    """rig(namespace, **parameters) -> (simulator node, controller), spun together; torn down
    before the executor. Rigs alive at the same time need namespaces of their own."""
    made = []

    def make(namespace="", **parameters):
        simulator = SimulatorNode(context=ros_context, namespace=namespace, parameter_overrides=[
            Parameter(name, value=value) for name, value in parameters.items()])
        controller = Controller(ros_context, namespace)
        spinner = spin(simulator, controller.node)
        made.append((spinner, simulator, controller))
        return simulator, controller

    yield make
    for spinner, simulator, controller in made:
        spinner.close()
        simulator.close()
        simulator.destroy_node()
        controller.node.destroy_node()


def test_closed_form_holding_torque_keeps_oh_1988_still_and_zero_torque_lets_it_fall(rig):
    theta0 = (0.4, -0.9)
    hold = oh_holding_torque(theta0)
    simulator, controller = rig(robot="oh_1988", initial_positions=list(theta0))
    rows, _ = run_lockstep(controller, lambda s: (["joint1", "joint2"], hold), 200)  # 0.5 s
    # stamp = sim time
    np.testing.assert_allclose(rows[:, 0], np.arange(201) * OH_PERIOD, atol=1e-9)
    assert np.max(np.abs(rows[:, 1:3] - theta0)) < 1e-8
    assert np.max(np.abs(rows[:, 3:5])) < 1e-7
    # applied effort published
    np.testing.assert_array_equal(rows[1:, 5:7], np.tile(hold, (200, 1)))
    wait_until(lambda: controller.clock
               and controller.clock[-1] == pytest.approx(rows[-1, 0], abs=1e-9),
               what="/clock at the last state's time")

    controller.reset()
    controller.reset(["joint1", "joint2"], theta0)
    rows, _ = run_lockstep(controller, lambda s: (["joint1", "joint2"], [0.0, 0.0]), 40)
    # positive angles point toward gravity: the unheld arm falls
    assert rows[-1, 1] - theta0[0] > 0.01


def test_zero_torque_fall_follows_the_closed_form_eq27_over_a_short_horizon(rig):
    theta0 = (0.0, -5.0 / 6.0)
    _, controller = rig(robot="oh_1988")
    # 0.2 s
    rows, last = run_lockstep(controller, lambda s: (["joint1", "joint2"], [0.0, 0.0]), 80)
    assert list(last.name) == ["joint1", "joint2"]
    exact_q, exact_qd = oh_free_fall(theta0, rows[:, 0])
    assert exact_q[-1, 0] > 0.1  # a real fall
    # Semi-implicit Euler runs ahead by about h/2 * speed: allow h * max speed.
    assert np.max(np.abs(rows[:, 1:3] - exact_q)) < OH_PERIOD * np.max(np.abs(exact_qd))
    assert np.max(np.abs(rows[:, 3:5] - exact_qd)) < 0.02 * np.max(np.abs(exact_qd))


def noisy_pd(state):
    error = np.array([0.3, -0.2]) - np.asarray(state.position)
    return ["joint3", "joint2"], list(reversed(400.0 * error - 60.0 * np.asarray(state.velocity)))


def test_lockstep_runs_are_bit_identical_for_the_same_commands_and_seed(rig):
    noise = {"disturbances.measurement_noise.enabled": True,
             "disturbances.measurement_noise.position_std": [1e-4, 1e-4],
             "disturbances.measurement_noise.velocity_std": [1e-3, 1e-3]}
    runs = []
    for run, seed in enumerate((7, 7, 8)):
        simulator, controller = rig(f"run{run}", **noise,
                                    **{"disturbances.measurement_noise.seed": seed})
        rows, _ = run_lockstep(controller, noisy_pd, 150)
        runs.append(rows)
        controller.reset()
        runs.append(run_lockstep(controller, noisy_pd, 150)[0])  # after a reset: the same again
        assert controller.reset().success
    assert np.array_equal(runs[0], runs[1]) and np.array_equal(runs[0], runs[2])
    assert np.array_equal(runs[2], runs[3])
    assert not np.array_equal(runs[0][:, 1:5], runs[4][:, 1:5])  # another seed: other noise
    # the PD moved the arm toward (0.3, -0.2)
    assert runs[0][-1, 1] > 1e-3 and runs[0][-1, 2] < -1e-3


def test_reset_returns_the_exact_state_restarts_time_and_rejects_bad_requests(rig):
    simulator, controller = rig(robot="oh_1988")
    run_lockstep(controller, lambda s: (["joint1"], [3.0]), 20)
    response = controller.reset(["joint2", "joint1"], [-0.25, 0.5], [0.125, -1.0])
    assert response.success, response.message
    assert list(response.state.name) == ["joint1", "joint2"]
    assert (list(response.state.position) == [0.5, -0.25]
            and list(response.state.velocity) == [-1.0, 0.125])
    assert list(response.state.effort) == [0.0, 0.0]
    assert stamp_to_seconds(response.state.header.stamp) == 0.0
    published = controller.next_state()
    assert as_row(published).tolist() == as_row(response.state).tolist()
    wait_until(lambda: controller.clock and controller.clock[-1] == 0.0, what="/clock back at 0")
    first, _ = run_lockstep(controller, lambda s: (["joint1", "joint2"], [1.0, -1.0]), 30,
                            published)
    controller.reset(["joint2", "joint1"], [-0.25, 0.5], [0.125, -1.0])
    again, _ = run_lockstep(controller, lambda s: (["joint1", "joint2"], [1.0, -1.0]), 30)
    assert np.array_equal(first, again)

    for names, positions, velocities, problem in (
            (["joint1", "elbow"], [0.0, 0.0], [], "elbow"),
            (["joint1"], [0.0, 1.0], [], "1 joint_names but 2 positions"),
            (["joint1"], [0.0], [1.0, 2.0], "velocities"),
            (["joint1"], [math.nan], [], "non-finite")):
        response = controller.reset(names, positions, velocities)
        assert not response.success and problem in response.message
        assert list(response.state.name) == ["joint1", "joint2"]


def test_restart_clock_false_keeps_published_time_running_across_resets(rig):
    _, controller = rig(robot="oh_1988", restart_clock_on_reset=False)
    rows, _ = run_lockstep(controller, lambda s: (["joint1"], [0.0]), 10)
    response = controller.reset()
    assert stamp_to_seconds(response.state.header.stamp) == pytest.approx(11 * OH_PERIOD, abs=1e-9)
    after, _ = run_lockstep(controller, lambda s: (["joint1"], [0.0]), 10)
    assert np.all(np.diff(np.concatenate([rows[:, 0], after[:, 0]])) > 0)
    np.testing.assert_array_equal(after[:, 1:], rows[:, 1:])  # the physics restarted all the same
    wait_until(lambda: controller.clock[-1] == pytest.approx(after[-1, 0], abs=1e-9),
               what="/clock")
    assert np.all(np.diff(controller.clock) >= 0)


def test_commands_name_joints_in_any_order_and_any_subset(rig):
    _, controller = rig(robot="oh_1988")
    state = controller.next_state()
    for names, efforts, expected in ((["joint2", "joint1"], [-2.0, 5.0], [5.0, -2.0]),
                                     (["joint2"], [1.5], [5.0, 1.5]),
                                     (["joint1", "joint2"], [0.25, 0.5], [0.25, 0.5])):
        controller.send(names, efforts, state.header.stamp)
        state = controller.next_state()
        assert list(state.effort) == expected


def test_bad_commands_are_rejected_with_a_warning_and_the_node_keeps_stepping(rig):
    simulator, controller = rig(robot="oh_1988")
    state = controller.next_state()
    controller.send(["joint1", "joint2"], [2.0, -1.0], state.header.stamp)
    state = controller.next_state()
    bad = ((["joint1", "elbow"], [1.0, 1.0], "unknown joint(s) ['elbow']"),
           (["joint2"], [math.nan], "non-finite"),
           (["joint1", "joint2"], [1.0], "2 names but 1 values"),
           (["joint1", "joint1"], [1.0, 2.0], "twice"))
    for names, efforts, _ in bad:
        message = JointState(name=names, effort=efforts)
        message.header.stamp = state.header.stamp
        controller.commands.publish(message)
        state = controller.next_state()  # a step all the same, with the held command
        assert list(state.effort) == [2.0, -1.0]
    assert stamp_to_seconds(state.header.stamp) == pytest.approx(5 * OH_PERIOD)
    assert simulator.rejected_command_count == 4
    wait_until(lambda: any("effort command rejected" in entry.msg for entry in controller.log),
               what="the rejection warning on /rosout")
    first = next(entry for entry in controller.log if "effort command rejected" in entry.msg)
    assert bad[0][2] in first.msg and first.level == Log.WARN


def test_lockstep_command_older_than_the_timeout_goes_to_zero_effort(rig):
    _, controller = rig(robot="oh_1988", command_timeout=0.05)
    _, state = run_lockstep(controller, lambda s: (["joint1"], [1.0]), 60)  # t = 0.15 s
    now = stamp_to_seconds(state.header.stamp)
    for stamp, expected in ((now - 0.06, 0.0),   # computed from a state 60 ms old: stale
                            (now - 0.04, 4.0),   # 40 ms old: still within the timeout
                            (None, 4.0),         # unstamped: counts as sent now
                            # from the future (not on /clock): counts as sent now
                            (now + 5.0, 4.0)):
        controller.send(["joint1"], [4.0], stamp)
        state = controller.next_state()
        assert state.effort[0] == expected, (stamp, now)
        now = stamp_to_seconds(state.header.stamp)


def test_elastic_arm_publishes_links_and_motors_and_takes_commands_at_the_motors(rig):
    simulator, controller = rig(robot="deluca_ulivi_1992_elastic")
    state = controller.next_state()
    assert list(state.name) == ["joint1", "joint2", "motor1", "motor2"]
    controller.send(["motor2", "motor1"], [20.0, 150.0], state.header.stamp)
    state = controller.next_state()
    assert list(state.effort[2:]) == [150.0, 20.0]
    controller.send(["joint1"], [5.0], state.header.stamp)
    state = controller.next_state()
    assert list(state.effort[2:]) == [150.0, 20.0] and simulator.rejected_command_count == 1
    assert len(state.position) == 4 and state.position[2] != state.position[0]  # springs deflect


def test_pause_stops_stepping_and_publishing_and_resume_restarts_the_loop(rig):
    simulator, controller = rig(robot="oh_1988")
    _, state = run_lockstep(controller, lambda s: (["joint1"], [1.0]), 5)
    assert controller.pause(True).success
    controller.send(["joint1"], [7.0], state.header.stamp)
    assert controller.no_state_within(0.3)
    clock_count = len(controller.clock)
    assert simulator.step_count == 5 and simulator.paused
    response = controller.pause(False)
    assert response.success and "running" in response.message
    resumed = controller.states.get(timeout=5)  # the waiting state again, so the loop can go on
    assert stamp_to_seconds(resumed.header.stamp) == pytest.approx(5 * OH_PERIOD)
    controller.send(["joint1"], [2.0], resumed.header.stamp)
    state = controller.next_state()
    assert (state.effort[0] == 2.0
            and stamp_to_seconds(state.header.stamp) == pytest.approx(6 * OH_PERIOD))
    assert len(controller.clock) > clock_count


@pytest.mark.parametrize("parameters, problem", [
    ({"robot": "/nowhere/arm.urdf"}, "/nowhere/arm.urdf"),
    ({"robot": "scara"}, "unknown robot 'scara'"),
    ({"stepping_mode": "fast"}, "stepping_mode"),
    ({"control_period": -1.0}, "control_period"),
    ({"substeps": 2.5}, "'substeps' (integer"),
    ({"robot": "oh_1988", "effort_limits": [1.0]}, "effort_limits"),
    ({"joint_names": ["joint1", "joint2"]}, "does not match"),
    ({"perturbation.damping_scale": 0.0}, "perturbation.damping_scale"),
    ({"perturbation.inertia_scale": [1.3, 0.75, 1.0]}, "perturbation.inertia_scale"),
])
def test_bad_parameters_fail_at_construction_naming_the_problem(ros_context, parameters, problem):
    with pytest.raises((SimulatorInputError, ILCInputError)) as caught:
        SimulatorNode(context=ros_context, parameter_overrides=[
            Parameter(name, value=value) for name, value in parameters.items()])
    assert problem in str(caught.value)


def test_node_declares_the_perturbation_parameters_with_their_values(rig):
    simulator, _ = rig(**{"perturbation.inertia_scale": [1.3, 0.75],
                          "perturbation.damping_scale": 0.8})
    assert list(simulator.get_parameter("perturbation.inertia_scale").value) == [1.3, 0.75]
    assert simulator.get_parameter("perturbation.damping_scale").value == 0.8
    info = simulator.simulator.robot_info()
    assert info["joint_inertia"] == pytest.approx({"joint2": 1.3 * 82.5, "joint3": 0.75 * 26.0})
    assert info["viscous_damping"] == pytest.approx({"joint2": 0.8 * 130.0, "joint3": 0.8 * 100.0})
    nominal, _ = rig("nominal")  # not given: declared with the default, the Table 1 arm
    assert [nominal.get_parameter(f"perturbation.{name}").value
            for name in ("inertia_scale", "damping_scale")] == [1.0, 1.0]
    assert not nominal.simulator.perturbation.active


def test_clock_period_changes_at_run_time_and_the_simulation_parameters_do_not(rig):
    simulator, controller = rig(robot="oh_1988", comand_timeout=0.1)  # sic: a typo is reported
    assert simulator.ignored_parameters == ["comand_timeout"]
    results = simulator.set_parameters([Parameter("clock_publish_period", value=0.01),
                                        Parameter("robot", value="deluca_1989")])
    assert results[0].successful and not results[1].successful
    assert simulator.get_parameter("robot").value == "oh_1988"
    state = controller.next_state()
    wait_until(lambda: controller.clock, what="/clock")
    controller.clock.clear()
    run_lockstep(controller, lambda s: (["joint1"], [0.0]), 40, state)  # 0.1 s
    wait_until(lambda: controller.clock and controller.clock[-1] >= 0.1 - 1e-9,
               what="/clock at 0.1 s")
    np.testing.assert_allclose(np.diff(controller.clock), 0.01, atol=1e-9)  # every 4th step
