"""The launch files' nodes started as ros2 launch starts them: the executables each Node names,
with the --ros-args launch_ros gives it (conftest.launched_arguments: the namespace, the parameter
files in order, a dict as the /** file launch_ros writes), on a ROS domain of the test's own.
Each node runs under the namespace and holds the values its files give (asked over its
get_parameters service), the names it uses resolve inside the namespace, and trials are learned
there: trial 2 plays the memory the namespaced learner learned from trial 1.

Oh-Bien-Suh's two-link arm: 1 s trials."""

from __future__ import annotations

import json
import pathlib
import time

import pytest
import yaml
from rclpy.node import Node
from rclpy.parameter import parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from std_srvs.srv import Trigger

from ilc_bringup.run_plan import learner_parameters
from ilc_core.trial_bag import bag_name, read_trial_bag
from ilc_formats.parameter_files import load_parameter_file, nest
from ilc_test_support import wait_until

pytestmark = pytest.mark.slow
PARAMS = pathlib.Path(__file__).resolve().parents[1] / "params"
SCENARIO = "oh_bien_suh_1988_two_link"
NAMESPACE = "arm1"
START_SEC = 120.0      # a busy machine: start-up of three processes
LEARN_SEC = 300.0


def learned(store_directory: pathlib.Path):
    try:
        return json.loads((store_directory / "store.json").read_text())["state"]["learned"]
    except (OSError, ValueError, KeyError):
        return []


def expected_values(files, node_name):
    """What rcl gives the node ``node_name`` (fully qualified) of these files, in order."""
    values = {}
    for path in files:
        values.update(load_parameter_file(path, node_name=node_name))
    return values


def same_parameter(file_value, node_value):
    """A file's value as the node holds it (a number given for all joints may be shown per
    joint; an integer given for a float parameter is a float)."""
    if isinstance(node_value, list) and not isinstance(file_value, list):
        return all(item == file_value for item in node_value)
    if isinstance(file_value, list) and isinstance(node_value, list):
        return len(file_value) == len(node_value) and all(
            same_parameter(a, b) for a, b in zip(file_value, node_value))
    return file_value == node_value


def parameters_held(probe, node_name, names, processes):
    """{name: value} node ``node_name`` holds, through rclpy's parameter client (asked again
    when an answer is lost right after discovery)."""
    client = AsyncParameterClient(probe, node_name)
    wait_until(lambda: client.services_are_ready(), START_SEC, f"{node_name}'s parameter "
               f"services", processes)
    for _ in range(5):
        future = client.get_parameters(sorted(names))
        deadline = time.monotonic() + 10
        while not future.done() and time.monotonic() < deadline:
            time.sleep(0.01)
        if future.done():
            values = future.result().values
            return {name: parameter_value_to_python(value)
                    for name, value in zip(sorted(names), values)}
    raise AssertionError(f"{node_name}: get_parameters never answered")


def assert_holds_its_files(probe, node_name, files, processes):
    expected = expected_values(files, node_name)
    assert expected, f"{node_name}: its files set nothing"
    held = parameters_held(probe, node_name, expected, processes)
    wrong = {key: (value, held[key]) for key, value in expected.items()
             if not same_parameter(value, held[key])}
    assert not wrong, f"{node_name}: (file, held) {wrong}"


def names_of(entries):
    return {name for name, _ in entries}


def wait_until_discovered(probe, ns: str, names=("ilc_learner", "ilc_controller", "sim_bridge"),
                          timeout: float = 30.0) -> None:
    """Discovery is asynchronous: a node that answered its parameters may not be in the probe's
    graph yet (a busy machine). Bounded, so a node that never appears fails here by name."""
    deadline = time.monotonic() + timeout
    while True:
        seen = set(probe.get_node_names_and_namespaces())
        missing = [name for name in names if (name, ns) not in seen]
        if not missing:
            return
        assert time.monotonic() < deadline, f"not discovered in {ns} within {timeout} s: {missing}"
        time.sleep(0.1)


def assert_names_resolve_inside_the_namespace(probe, over_topics: bool,
                                              timeout: float = 30.0) -> None:
    """``over_topics``: the controller drives the simulator over topics (started alone); in the
    composed process it drives it through the direct port: no reset client, no command topic.
    The endpoints are discovered after their nodes: checked again until they hold or
    ``timeout``, then the last failure is raised."""
    wait_until_discovered(probe, f"/{NAMESPACE}", timeout=timeout)
    deadline = time.monotonic() + timeout
    while True:
        try:
            check_names_inside_the_namespace(probe, over_topics)
            return
        except AssertionError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.2)


def check_names_inside_the_namespace(probe, over_topics: bool) -> None:
    ns = f"/{NAMESPACE}"
    clients = names_of(probe.get_client_names_and_types_by_node("ilc_controller", ns))
    assert f"{ns}/ilc_learner/get_next_memory" in clients, clients
    assert (f"{ns}/sim_bridge/reset" in clients) == over_topics, clients
    publishers = names_of(probe.get_publisher_names_and_types_by_node("ilc_controller", ns))
    assert f"{ns}/trial_finished" in publishers, publishers
    assert (f"{ns}/effort_commands" in publishers) == over_topics, publishers
    subscriptions = names_of(probe.get_subscriber_names_and_types_by_node("ilc_learner", ns))
    assert f"{ns}/trial_finished" in subscriptions, subscriptions
    services = names_of(probe.get_service_names_and_types_by_node("ilc_learner", ns))
    assert f"{ns}/ilc_learner/get_next_memory" in services, services
    services = names_of(probe.get_service_names_and_types_by_node("sim_bridge", ns))
    assert f"{ns}/sim_bridge/reset" in services, services
    # nothing of the robot outside its namespace
    assert not {name for name, namespace in probe.get_node_names_and_namespaces()
                if namespace == "/" and name in ("ilc_learner", "ilc_controller", "sim_bridge")}


def assert_trial_2_played_the_namespaced_learners_memory(trial_directory):
    record = read_trial_bag(trial_directory / bag_name(2))
    assert record.memory.provenance.learner == f"/{NAMESPACE}/ilc_learner"
    assert record.custom_data["ilc.node"] == f"/{NAMESPACE}/ilc_controller"


@pytest.fixture
def probe(ros_context, spin):
    node = Node("launch_probe", context=ros_context)
    spin(node)
    yield node
    node.destroy_node()


def start_launched(ros_processes, ros_arguments_of, nodes, directory):
    """Each node's executable with the ROS arguments ros2 launch gives it: {executable: (Popen,
    its parameter files)}."""
    started = {}
    for node in nodes:
        arguments = ros_arguments_of(node, directory)
        files = [arguments[i + 1] for i, flag in enumerate(arguments) if flag == "--params-file"]
        assert f"__ns:=/{NAMESPACE}" in arguments
        started[node.kwargs["executable"]] = (
            ros_processes.start(node.kwargs["package"], node.kwargs["executable"], *arguments),
            files)
    return started


def assert_stopped_cleanly(results):
    for code, output in results:
        assert code == 0 and "Traceback" not in output, output


def test_a_namespaced_learning_run_starts_with_its_files_and_learns_in_its_namespace(
        launch_file, ros_arguments_of, ros_processes, probe, tmp_path):
    run = tmp_path / "run"
    nodes = launch_file("learning_run.launch.py").nodes(scenario=SCENARIO, trials=2,
                                                        run_directory=run, namespace=NAMESPACE)
    started = start_launched(ros_processes, ros_arguments_of, nodes, tmp_path)
    processes = [process for process, _ in started.values()]
    try:
        learner, learner_files = started["learner"]
        composed, composed_files = started["sim_and_controller"]
        assert_holds_its_files(probe, f"/{NAMESPACE}/ilc_learner", learner_files, processes)
        assert_holds_its_files(probe, f"/{NAMESPACE}/ilc_controller", composed_files, processes)
        assert_holds_its_files(probe, f"/{NAMESPACE}/sim_bridge", composed_files, processes)
        assert_names_resolve_inside_the_namespace(probe, over_topics=False)
        wait_until(lambda: len(learned(run / "store")) >= 2, LEARN_SEC, "trials 1 and 2 learned",
                   processes)
    finally:
        results = [ros_processes.stop(process) for process in processes]
    assert_stopped_cleanly(results)
    assert_trial_2_played_the_namespaced_learners_memory(run / "trials")


def request_trial(client, trial, processes):
    """~/run_trial, asked again if unanswered (an answer can be lost right after discovery)."""
    for _ in range(5):
        future = client.call_async(Trigger.Request())
        deadline = time.monotonic() + 10
        while not future.done() and time.monotonic() < deadline:
            for process in processes:
                assert process.poll() is None, f"a process died: {process.communicate()[0]}"
            time.sleep(0.01)
        if future.done():
            result = future.result()
            # an earlier, unanswered request may have started the trial already
            assert result.success or result.message.startswith(f"trial {trial} is"), \
                result.message
            return
    raise AssertionError("~/run_trial never answered")


def test_the_learner_and_the_controller_alone_run_a_users_robot_in_its_namespace(
        launch_file, ros_arguments_of, ros_processes, probe, tmp_path):
    """The user's robot here is the simulator (its driver), started on its own in the
    namespace; the user's scenario file is the shipped scenario on the controller's trajectory,
    as ilc run's learner.yaml is."""
    controller_file = PARAMS / "controller_oh_1988.yaml"
    scenario_file = tmp_path / "my_arm.yaml"
    scenario_file.write_text(yaml.safe_dump({"/**/ilc_learner": {"ros__parameters": nest(
        learner_parameters([PARAMS / f"{SCENARIO}.yaml"], [], controller_file))}}))
    trials, store = tmp_path / "trials", tmp_path / "store"
    nodes = [*launch_file("learner.launch.py").nodes(
                 scenario_file=scenario_file, store_directory=store, trial_directory=trials,
                 namespace=NAMESPACE),
             *launch_file("controller.launch.py").nodes(
                 controller_file=controller_file, trial_directory=trials, namespace=NAMESPACE)]
    robot = ros_processes.start("sim_bridge", "simulator", "-r", f"__ns:=/{NAMESPACE}",
                                "--params-file", str(PARAMS / "sim_oh_1988.yaml"))
    started = start_launched(ros_processes, ros_arguments_of, nodes, tmp_path)
    processes = [robot, *(process for process, _ in started.values())]
    try:
        learner_files, controller_files = started["learner"][1], started["controller"][1]
        assert_holds_its_files(probe, f"/{NAMESPACE}/ilc_learner", learner_files, processes)
        assert_holds_its_files(probe, f"/{NAMESPACE}/ilc_controller", controller_files, processes)
        held = parameters_held(probe, f"/{NAMESPACE}/ilc_learner",
                               ["store.directory", "trial.directory"], processes)
        assert held == {"store.directory": str(store), "trial.directory": str(trials)}
        assert parameters_held(probe, f"/{NAMESPACE}/ilc_controller", ["trial.directory"],
                               processes) == {"trial.directory": str(trials)}
        assert_names_resolve_inside_the_namespace(probe, over_topics=True)
        client = probe.create_client(Trigger, f"/{NAMESPACE}/ilc_controller/run_trial")
        wait_until(client.service_is_ready, START_SEC, "~/run_trial", processes)
        for trial in (1, 2):
            request_trial(client, trial, processes)
            wait_until(lambda: len(learned(store)) >= trial, LEARN_SEC,
                       f"trial {trial} learned", processes)
    finally:
        results = [ros_processes.stop(process) for process in processes]
    assert_stopped_cleanly(results)
    assert_trial_2_played_the_namespaced_learners_memory(trials)
