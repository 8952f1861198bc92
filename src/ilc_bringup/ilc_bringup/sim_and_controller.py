"""The simulator and the controller composed in one process, on one executor.

This is how a controller manager hosts its controllers next to the hardware: the controller's
loop reads the simulator's state, computes the command, writes it and steps the physics, each
control period, with no message in between (hardware.port direct, the default here: the
simulator's direct port, sim_bridge/direct_port.py, driven by ilc_controller/direct_drive.py);
joint_states and /clock are still published for observers, at joint_states.publish_rate. With
``-p hardware.port:=topics`` the two exchange joint_states and effort_commands over DDS as two
processes would. Both are ordinary nodes on the graph (``ros2 node list`` shows /sim_bridge and
/ilc_controller), with their services and parameters; each reads its own section of the
parameter files (``--params-file params/sim_<robot>.yaml --params-file
params/controller_<robot>.yaml``). The process spins rclpy's EventsExecutor unless
``-p executor:=single`` is given.
"""

from __future__ import annotations

import gc
from typing import Optional

from ilc_controller.controller_node import PROGRAM as CONTROLLER, ControllerNode
from ilc_ros.node_main import NodeProgram, main_for
from sim_bridge.simulator_node import PROGRAM as SIMULATOR, SimulatorNode


class Composition:
    """The two factories of the program: the controller is handed the simulator built before it
    (``SimulatorNode.direct_port``, taken only when hardware.port is direct; none for a simulator
    that cannot be driven so: realtime, or commanded by trajectories). The one place that knows
    both packages."""

    def __init__(self):
        self.simulator_node: Optional[SimulatorNode] = None

    def simulator(self, **node_options) -> SimulatorNode:
        self.simulator_node = SimulatorNode(**node_options)
        return self.simulator_node

    def controller(self, **node_options) -> ControllerNode:
        simulator = self.simulator_node
        hardware = (simulator.direct_port
                    if simulator is not None and simulator.can_be_driven_directly else None)
        controller = ControllerNode(hardware=hardware, **node_options)
        # What start-up made (rclpy, numpy, PyBullet, the nodes: ~100,000 objects) lives as long
        # as the process: kept out of the garbage collector's sight, a full collection during a
        # trial (about 0.1 s of the loop's time here) traverses only what the trials made.
        gc.freeze()
        return controller


_COMPOSITION = Composition()
PROGRAM = NodeProgram(
    "sim_and_controller", __doc__.split("\n\n")[0] + "\n\n" + __doc__.split("\n\n")[1],
    (_COMPOSITION.simulator, _COMPOSITION.controller), (*SIMULATOR.tables, *CONTROLLER.tables),
    default_executor="events")
main = main_for(PROGRAM)
