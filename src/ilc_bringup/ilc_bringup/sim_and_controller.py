"""The simulator and the controller composed in one process, on one executor.

This is how a controller manager hosts its controllers next to the hardware: in the lockstep
loop every step is a state and a command, and within one process the two nodes exchange them
without waking another process (measured: 2.6-5.0 s for the 9 s, 22,501-step trial of the 1989
arm, against 12-25 s across two processes). Both are ordinary nodes on the graph (``ros2 node
list`` shows /sim_bridge and /ilc_controller); each reads its own section of the parameter files
(``--params-file params/sim_<robot>.yaml --params-file params/controller_<robot>.yaml``).
The process spins rclpy's EventsExecutor unless ``-p executor:=single`` is given.
"""

from ilc_controller.controller_node import PROGRAM as CONTROLLER
from ilc_ros.node_main import NodeProgram, main_for
from sim_bridge.simulator_node import PROGRAM as SIMULATOR

PROGRAM = NodeProgram(
    "sim_and_controller", __doc__.split("\n\n")[0] + "\n\n" + __doc__.split("\n\n")[1],
    (*SIMULATOR.factories, *CONTROLLER.factories), (*SIMULATOR.tables, *CONTROLLER.tables),
    default_executor="events")
main = main_for(PROGRAM)
