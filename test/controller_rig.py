"""Test helpers: the simulator and the controller nodes in one process, and a stand-in learner."""

from __future__ import annotations

import numpy as np
from ilc_msgs.msg import FeedforwardMemory, TrialFinished
from ilc_msgs.srv import GetNextMemory
from rclpy.node import Node
from rclpy.parameter import Parameter

from ilc_controller.controller_node import ControllerNode
from ilc_controller.trial_loop import Phase
from ilc_core.memory_message import build_memory_message
from ilc_ros.messages import MESSAGE_CLASSES
from ilc_ros.qos import ANNOUNCE_QOS, LATCHED_QOS
from ilc_core.trial import Memory, MemoryProvenance
from ilc_formats.parameter_files import load_parameter_file
from sim_bridge.simulator_node import SimulatorNode

from ilc_test_support import PARAMS, wait_until  # noqa: F401 (the tests use rig.wait_until)

ROBOTS = ("deluca_1989", "oh_1988", "deluca_ulivi_1992_elastic", "kuka_iiwa")


def parameters(path, node_name, **overrides):
    flat = load_parameter_file(path, node_name)
    flat.update(overrides)
    return [Parameter(name, value=value) for name, value in flat.items()]


class MemoryServer:
    """A stand-in learner: serves
    ``memory_for(trial_index, joint_names) -> FeedforwardMemory | None``
    on ilc_learner/get_next_memory and records every trial_finished announcement."""

    def __init__(self, context, memory_for, namespace=""):
        self.node = Node("ilc_learner", context=context, namespace=namespace)
        self.memory_for, self.requests, self.finished = memory_for, [], []
        self.service = self.node.create_service(GetNextMemory, "ilc_learner/get_next_memory",
                                                self._serve)
        self.node.create_subscription(TrialFinished, "trial_finished", self.finished.append,
                                      ANNOUNCE_QOS)
        self.topic = self.node.create_publisher(FeedforwardMemory, "feedforward_memory",
                                                LATCHED_QOS)

    def _serve(self, request, response):
        self.requests.append((request.trial_index, list(request.joint_names)))
        memory = self.memory_for(request.trial_index, list(request.joint_names))
        response.success = memory is not None
        response.message = "" if memory is not None else "nothing learned yet"
        if memory is not None:
            response.memory = memory
        return response


def constant_memory(joints, period, n_samples, value, trial_index=1, injection="effort"):
    values = np.tile(np.asarray(value, dtype=float), (n_samples, 1))
    memory = Memory(tuple(joints), period, values, trial_index=trial_index, injection=injection,
                    provenance=MemoryProvenance(law="constant_test", source_trial_index=0,
                                                learner="MemoryServer"))
    return build_memory_message(memory, MESSAGE_CLASSES)


def make_pair(context, robot, trial_directory, namespace="", controller_overrides=None,
              sim_overrides=None):
    """(simulator node, controller node) for ``robot`` from the params files; the controller runs
    no trial by itself (trial.count 0) and plays zeros after 0.3 s without a learner
    (learner.fallback zero) unless overridden."""
    sim = SimulatorNode(context=context, namespace=namespace, parameter_overrides=parameters(
        PARAMS / f"sim_{robot}.yaml", "sim_bridge", **(sim_overrides or {})))
    settings = {"trial.directory": str(trial_directory), "trial.start_delay": 0.0,
                "learner.timeout": 0.3, "learner.fallback": "zero"}
    settings.update(controller_overrides or {})
    controller = ControllerNode(context=context, namespace=namespace,
                                parameter_overrides=parameters(
                                    PARAMS / f"controller_{robot}.yaml", "ilc_controller",
                                    **settings))
    return sim, controller


def run_one_trial(controller, timeout=60.0):
    """Start one trial on an idle ``controller`` (spun elsewhere) and wait for its
    TrialFinished."""
    count = controller.finished_count
    wait_until(lambda: controller.phase is Phase.IDLE, timeout, "the controller to be idle")
    future = controller.executor.create_task(controller.start_trial)
    wait_until(future.done, 10, "the trial to start")
    wait_until(lambda: controller.finished_count > count, timeout, "trial_finished")
    return controller.finished[-1]
