"""What a ROS user expects of the installed `simulator` and `controller` executables, each
checked over a real graph with the executables started as `ros2 run` starts them:

* every declared parameter answers `ros2 param get`, and a `ros2 param dump` (done here as the
  CLI does it: list_parameters + get_parameters, the YAML it prints) fed back with --params-file
  starts a node with the same parameters and the same start-up;
* a node in a namespace (-r __ns:=/arm1) picks up the shipped files (keyed /**/<node>), and a
  file that sets nothing for the node is warned about, naming the file and its sections;
* one SIGINT, two in quick succession, or SIGTERM: exit 0, no traceback;
* bags go to an absolute, resolved directory (the default one shown in the start-up log), and a
  second run into the same directory writes trial_0001.1;
* Ctrl-C or SIGTERM in the middle of a trial writes what was recorded as an `_aborted` bag.
"""

import pathlib
import signal
import subprocess
import time

import numpy as np
import pytest
import yaml
from ilc_msgs.msg import TrialFinished
from rcl_interfaces.msg import ParameterType
from rcl_interfaces.srv import GetParameters, ListParameters
from rclpy.node import Node
from rclpy.parameter import parameter_value_to_python
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from ilc_core.trial_bag import TrialBagError, read_trial_bag
from ilc_formats.parameter_files import load_parameter_file
from ilc_ros.parameters import parameter_file_arguments
from ilc_ros.qos import ANNOUNCE_QOS, SIGNAL_QOS
from ilc_test_support import PARAMS, wait_until

EXECUTABLES = {"sim_bridge": ("sim_bridge", "simulator"),
               "ilc_controller": ("ilc_controller", "controller"),
               "ilc_learner": ("ilc_learner", "learner")}
# A service each node creates last, just before it spins: once it answers, the node is up.
READY_SERVICE = {"sim_bridge": ("pause",), "ilc_controller": ("run_trial",),
                 "ilc_learner": ("reset_memory",)}
ZERO_FALLBACK = ["-p", "learner.fallback:=zero", "-p", "learner.timeout:=0.3"]


def start(ros_processes, node, *ros_arguments, cwd=None):
    """The installed executable of ``node`` in its own process group (a terminal's Ctrl-C is
    not what is tested: the signals are sent to the process)."""
    package, name = EXECUTABLES[node]
    command = [str(ros_processes.executable(package, name)), "--ros-args", *ros_arguments]
    process = subprocess.Popen(command, env=ros_processes.env, stdout=subprocess.PIPE,
                               stderr=subprocess.STDOUT, text=True, cwd=cwd,
                               start_new_session=True)
    ros_processes.started.append(process)
    return process


def full_name(node, namespace=""):
    return f"{namespace.rstrip('/')}/{node}"


def on_graph(probe, node, namespace=""):
    """Whether a server of the node's last service is on the graph (a client of ours does not
    count)."""
    return probe.count_services(f"{full_name(node, namespace)}/{READY_SERVICE[node][0]}") > 0


def wait_until_up(probe, node, process, namespace=""):
    wait_until(lambda: on_graph(probe, node, namespace), 60,
               f"{full_name(node, namespace)} on the graph", (process,))


def wait_until_gone(probe, node, namespace=""):
    """After a node stopped: until the graph forgets it, so that the next one's services are its
    own."""
    wait_until(lambda: not on_graph(probe, node, namespace), 30,
               f"{full_name(node, namespace)} to leave the graph")


def stopped(process, *signals, timeout=60, storm=False):
    """Send ``signals`` (a few ms apart; with ``storm``, SIGINT every 2 ms after them until the
    process is gone, through its whole shutdown); (exit status, output)."""
    for number in signals:
        process.send_signal(number)
        time.sleep(0.01)
    deadline = time.monotonic() + timeout
    while storm and process.poll() is None and time.monotonic() < deadline:
        try:
            process.send_signal(signal.SIGINT)
        except ProcessLookupError:
            break
        time.sleep(0.002)
    try:
        output, _ = process.communicate(timeout=timeout)
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()
    return process.returncode, output


def parameters_of(probe, call_service, name):
    """{parameter: (type, value)} of node ``name``, asked as `ros2 param dump` asks."""
    lister = probe.create_client(ListParameters, f"{name}/list_parameters")
    getter = probe.create_client(GetParameters, f"{name}/get_parameters")
    names = sorted(call_service(lister, ListParameters.Request(), timeout=30).result.names)
    values = call_service(getter, GetParameters.Request(names=names), timeout=30).values
    assert len(values) == len(names)
    return {name: (value.type, parameter_value_to_python(value))
            for name, value in zip(names, values)}


def dump_text(name, parameters):
    """What `ros2 param dump <name>` prints (ros2param's DumpVerb: nested on '.', yaml.dump)."""
    tree = {}
    for key, (_, value) in parameters.items():
        branch, parts = tree, key.split(".")
        for part in parts[:-1]:
            branch = branch.setdefault(part, {})
        branch[parts[-1]] = value
    return yaml.dump({name: {"ros__parameters": tree}}, default_flow_style=False) + "\n"


def info_lines(output):
    """The INFO messages of a run, without the time stamps (the node's description of itself)."""
    return [line.split("]: ", 1)[1] for line in output.splitlines()
            if line.startswith("[INFO]") and "]: " in line and "stopping" not in line]


def same_parameter(file_value, node_value):
    """A file's value as the node holds it (a number given for all joints may be shown per
    joint)."""
    if isinstance(node_value, list) and not isinstance(file_value, list):
        return all(item == file_value for item in node_value)
    return file_value == node_value


@pytest.fixture
def probe(ros_context, spin):
    node = Node("conventions_probe", context=ros_context)
    spin(node)
    yield node
    node.destroy_node()


@pytest.mark.parametrize("node, file, namespace", [
    ("sim_bridge", "sim_oh_1988.yaml", "/arm1"),
    ("ilc_controller", "controller_oh_1988.yaml", ""),
    ("ilc_controller", "controller_deluca_1989.yaml", "/arm1"),
    ("ilc_learner", "oh_bien_suh_1988_two_link.yaml", "/arm1"),
])
def test_every_parameter_has_a_value_a_file_applies_in_a_namespace_and_a_dump_is_the_same_node(
        ros_processes, probe, call_service, tmp_path, node, file, namespace):
    remap = ["-r", f"__ns:={namespace}"] if namespace else []
    if node == "ilc_learner":  # its store, not the working directory's
        remap += ["-p", f"store.directory:={tmp_path / 'store'}"]
    name = full_name(node, namespace)
    first = start(ros_processes, node, *remap, "--params-file", str(PARAMS / file))
    wait_until_up(probe, node, first, namespace)
    seen = parameters_of(probe, call_service, name)
    code, output = stopped(first, signal.SIGINT)
    assert code == 0 and "Traceback" not in output and "sets nothing" not in output, output
    wait_until_gone(probe, node, namespace)

    unset = [key for key, (kind, value) in seen.items()
             if kind == ParameterType.PARAMETER_NOT_SET or value is None or value == []]
    assert not unset, f"parameters without a value: {unset}"
    # the namespaced node got its file
    for key, value in load_parameter_file(PARAMS / file, node_name=name).items():
        assert same_parameter(value, seen[key][1]), (key, value, seen[key])

    dump = tmp_path / "dump.yaml"
    dump.write_text(dump_text(name, seen))
    second = start(ros_processes, node, *remap, "--params-file", str(dump))
    wait_until_up(probe, node, second, namespace)
    again = parameters_of(probe, call_service, name)
    code, output_again = stopped(second, signal.SIGINT)
    assert code == 0 and "Traceback" not in output_again, output_again
    assert again == seen
    assert dump_text(name, again) == dump.read_text()      # byte for byte
    # the same node: robot, gains, reference, bags, ...
    assert info_lines(output_again) == info_lines(output)


@pytest.mark.parametrize("signals, storm", [((signal.SIGINT,), False),
                                            ((signal.SIGINT, signal.SIGINT), False),
                                            ((signal.SIGTERM,), False), ((signal.SIGTERM,), True)],
                         ids=["sigint", "two_sigints", "sigterm",
                              "sigterm_then_sigints_until_gone"])
@pytest.mark.parametrize("node", ["sim_bridge", "ilc_controller", "ilc_learner"])
def test_each_executable_exits_0_without_a_traceback_on_sigint_twice_sigint_and_sigterm(
        ros_processes, probe, node, signals, storm, tmp_path):
    arguments = ["--params-file", str(PARAMS / {
        "sim_bridge": "sim_oh_1988.yaml", "ilc_controller": "controller_oh_1988.yaml",
        "ilc_learner": "oh_bien_suh_1988_two_link.yaml"}[node])]
    if node == "ilc_learner":
        arguments += ["-p", f"store.directory:={tmp_path / 'store'}"]
    process = start(ros_processes, node, *arguments)
    wait_until_up(probe, node, process)
    code, output = stopped(process, *signals, storm=storm)
    assert code == 0, output
    assert "Traceback" not in output and "KeyboardInterrupt" not in output, output
    # the first signal handled is named (pending ones are handled in signal number order)
    assert (": stopping" if storm else f"{signal.Signals(signals[0]).name}: stopping") in output


def test_a_parameter_file_that_sets_nothing_for_the_node_is_warned_about_naming_its_sections(
        ros_processes, probe, ros_env, tmp_path):
    # the simulator given the controller's file: it warns and runs its default robot
    controller_file = PARAMS / "controller_oh_1988.yaml"
    process = start(ros_processes, "sim_bridge", "--params-file", str(controller_file))
    wait_until_up(probe, "sim_bridge", process)
    code, output = stopped(process, signal.SIGINT)
    assert code == 0, output
    wait_until_gone(probe, "sim_bridge")
    assert (f"parameter file {controller_file} sets nothing for /sim_bridge: its sections are "
            "['/**/ilc_controller']") in output
    # a file keyed for another namespace, given to a node in /arm1
    other = tmp_path / "arm2.yaml"
    other.write_text("/arm2/sim_bridge:\n  ros__parameters:\n    robot: oh_1988\n")
    process = start(ros_processes, "sim_bridge", "-r", "__ns:=/arm1", "--params-file", str(other),
                    "--params-file", str(PARAMS / "sim_oh_1988.yaml"))
    wait_until_up(probe, "sim_bridge", process, "/arm1")
    code, output = stopped(process, signal.SIGINT)
    assert code == 0 and "oh_1988 (lockstep" in output, output
    assert (f"parameter file {other} sets nothing for /arm1/sim_bridge: its sections are "
            "['/arm2/sim_bridge']") in output
    assert "sim_oh_1988.yaml sets nothing" not in output
    # the controller given the simulator's file: the warning, then one FATAL line naming what it
    # lacks
    simulator_file = PARAMS / "sim_oh_1988.yaml"
    result = subprocess.run([str(ros_processes.executable("ilc_controller", "controller")),
                             "--ros-args", "--params-file", str(simulator_file)],
                            env=ros_env, capture_output=True, text=True, timeout=60)
    output = result.stdout + result.stderr
    assert result.returncode == 1 and "Traceback" not in output, output
    assert (f"parameter file {simulator_file} sets nothing for /ilc_controller: its sections are "
            "['/**/sim_bridge']") in output
    fatal = [line for line in output.splitlines() if "FATAL" in line]
    assert len(fatal) == 1 and "parameter 'joints' is required" in fatal[0], output


def test_a_controller_started_without_a_parameter_file_is_no_robot_it_stops_naming_what_is_missing(
        ros_env, ros_processes):
    result = subprocess.run([str(ros_processes.executable("ilc_controller", "controller"))],
                            env=ros_env, capture_output=True, text=True, timeout=60)
    output = result.stdout + result.stderr
    fatal = [line for line in output.splitlines() if "FATAL" in line]
    assert result.returncode == 1 and "Traceback" not in output, output
    assert (len(fatal) == 1 and "cannot start" in fatal[0]
            and "parameter 'joints' is required" in fatal[0])


def test_parameter_files_are_found_in_the_ros_arguments_as_rcl_reads_them():
    arguments = ["controller", "--ros-args", "-p", "a:=--params-file", "--params-file", "one.yaml",
                 "--", "--params-file", "not_ros.yaml", "--ros-args", "-r", "__ns:=/x",
                 "--params-file", "two.yaml"]
    assert parameter_file_arguments(arguments) == ["one.yaml", "two.yaml"]


def run_trial(probe, call_service, finished, process, count):
    client = probe.create_client(Trigger, "/ilc_controller/run_trial")
    for _ in range(3):  # an earlier, unanswered request may have started it already
        result = call_service(client, Trigger.Request(), timeout=30)
        if result.success or "is " in result.message:
            break
    wait_until(lambda: len(finished) >= count, 120, f"trial_finished #{count}", (process,))
    return finished[count - 1]


def test_bags_go_to_an_absolute_resolved_directory_and_a_second_run_does_not_overwrite_the_first(
        ros_processes, probe, call_service, tmp_path):
    finished = []
    probe.create_subscription(TrialFinished, "/trial_finished", finished.append, ANNOUNCE_QOS)
    simulator = start(ros_processes, "sim_bridge", "--params-file",
                      str(PARAMS / "sim_oh_1988.yaml"))
    wait_until_up(probe, "sim_bridge", simulator)
    # the default directory: ./ilc_trials, shown absolute in the log and in the parameter
    controller = start(ros_processes, "ilc_controller", "--params-file",
                       str(PARAMS / "controller_oh_1988.yaml"), *ZERO_FALLBACK, cwd=tmp_path)
    wait_until_up(probe, "ilc_controller", controller)
    directory = parameters_of(probe, call_service, "/ilc_controller")["trial.directory"][1]
    code, output = stopped(controller, signal.SIGINT)
    assert code == 0 and directory == str(tmp_path.resolve() / "ilc_trials")
    assert f"bags in {directory} (mcap)" in output, output
    wait_until_gone(probe, "ilc_controller")

    relative = "runs/../runs/today"
    bags = []
    for run in (1, 2):
        controller = start(ros_processes, "ilc_controller", "--params-file",
                           str(PARAMS / "controller_oh_1988.yaml"),
                           "-p", f"trial.directory:={relative}", *ZERO_FALLBACK, cwd=tmp_path)
        wait_until_up(probe, "ilc_controller", controller)
        message = run_trial(probe, call_service, finished, controller, run)
        code, output = stopped(controller, signal.SIGINT)
        assert code == 0 and "Traceback" not in output, output
        wait_until_gone(probe, "ilc_controller")
        assert message.outcome == TrialFinished.OUTCOME_COMPLETE, message.abort_reason
        bags.append(pathlib.Path(message.bag_path))
    code, output = stopped(simulator, signal.SIGINT)
    assert code == 0, output
    today = tmp_path.resolve() / "runs" / "today"
    assert bags == [today / "trial_0001", today / "trial_0001.1"]
    for bag in bags:
        assert bag.is_absolute() and bag.is_dir() and read_trial_bag(bag).trial.n_samples == 401


@pytest.mark.parametrize("stop_signal", [signal.SIGINT, signal.SIGTERM], ids=["sigint", "sigterm"])
def test_stopping_the_controller_mid_trial_writes_what_was_recorded_as_an_aborted_bag(
        ros_processes, probe, call_service, tmp_path, stop_signal):
    errors = []
    probe.create_subscription(JointState, "/ilc_controller/tracking_error", errors.append,
                              SIGNAL_QOS)
    simulator = start(ros_processes, "sim_bridge", "--params-file",
                      str(PARAMS / "sim_deluca_1989.yaml"))
    # the 9 s trial of the 1989 arm (22,501 samples) takes several seconds across two processes
    controller = start(ros_processes, "ilc_controller", "--params-file",
                       str(PARAMS / "controller_deluca_1989.yaml"),
                       "-p", f"trial.directory:={tmp_path / 'trials'}", *ZERO_FALLBACK)
    wait_until_up(probe, "sim_bridge", simulator)
    wait_until_up(probe, "ilc_controller", controller)
    result = call_service(probe.create_client(Trigger, "/ilc_controller/run_trial"),
                          Trigger.Request(), timeout=30)
    assert result.success or "is " in result.message, result.message
    wait_until(lambda: len(errors) >= 1000, 120, "1000 samples of the trial",
               (simulator, controller))
    code, output = stopped(controller, stop_signal)
    assert code == 0 and "Traceback" not in output, output
    code_simulator, simulator_output = stopped(simulator, signal.SIGINT)
    assert code_simulator == 0, simulator_output
    bag = tmp_path / "trials" / "trial_0001_aborted"
    assert bag.is_dir(), output
    with pytest.raises(TrialBagError, match="aborted"):
        read_trial_bag(bag)
    record = read_trial_bag(bag, allow_aborted=True)
    assert (record.outcome == "aborted"
            and "shut down while the trial was running" in record.abort_reason)
    recorded = record.trial.n_samples
    assert 1000 <= recorded < 22501 and record.custom_data["ilc.n_recorded"] == str(recorded)
    assert np.all(np.isfinite(record.trial.position)) and record.trial.trial_index == 1
