r"""A learning run on a full ROS 2 install: the simulator, the controller and the learner.

    ros2 launch ilc_bringup learning_run.launch.py scenario:=deluca_paesano_ulivi_1989 \
        robot:=deluca_1989
    ros2 launch ilc_bringup learning_run.launch.py layout:=separate trials:=12

scenario names a file params/<scenario>.yaml (the learner's), robot the pair
params/sim_<robot>.yaml and params/controller_<robot>.yaml, both looked up in params_dir.
``ilc run`` does the same from a shell, and prints the table and the plots. A learner that dies
is started again after learner_respawn_delay s, at most learner_respawns times (as ``ilc run``
does): it goes on from its crash-safe store, and the controller (learner.fallback wait) asks it
again meanwhile.
"""

import os

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from ilc_bringup.run_plan import LEARNER_RESTARTS, WAIT_FOR_LEARNER_SEC


def _nodes(context):
    params = LaunchConfiguration("params_dir").perform(context)
    scenario = os.path.join(params, LaunchConfiguration("scenario").perform(context) + ".yaml")
    robot = LaunchConfiguration("robot").perform(context)
    simulator = os.path.join(params, f"sim_{robot}.yaml")
    controller = os.path.join(params, f"controller_{robot}.yaml")
    trials = int(LaunchConfiguration("trials").perform(context))
    trial_directory = os.path.abspath(LaunchConfiguration("trial_directory").perform(context))
    # wait, for as long as ilc run waits: a respawned learner answers the request sent again
    run = {"trial.count": trials, "trial.directory": trial_directory, "learner.fallback": "wait",
           "learner.timeout": WAIT_FOR_LEARNER_SEC}
    learner = Node(package="ilc_learner", executable="learner", output="screen",
                   respawn=True, respawn_delay=float(
                       LaunchConfiguration("learner_respawn_delay").perform(context)),
                   respawn_max_retries=int(
                       LaunchConfiguration("learner_respawns").perform(context)),
                   parameters=[scenario, {
                       "trial.directory": trial_directory,
                       "service.wait_timeout": WAIT_FOR_LEARNER_SEC,
                       "store.directory": os.path.abspath(
                           LaunchConfiguration("store_directory").perform(context))}])
    if LaunchConfiguration("layout").perform(context) == "composed":
        return [learner, Node(package="ilc_bringup", executable="sim_and_controller",
                              output="screen",
                              parameters=[simulator, controller, run])]
    # Across processes every lockstep step wakes the other process twice: the EventsExecutor costs
    # a fraction of the SingleThreadedExecutor's CPU per wake-up (as ilc run --processes separate).
    events = {"executor": "events"}
    return [learner,
            Node(package="sim_bridge", executable="simulator", output="screen",
                 parameters=[simulator, events]),
            Node(package="ilc_controller", executable="controller", output="screen",
                 parameters=[controller, run, events])]


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument("scenario", default_value="deluca_paesano_ulivi_1989",
                              description="params/<scenario>.yaml: the learner's scenario"),
        DeclareLaunchArgument("robot", default_value="deluca_1989",
                              description="params/sim_<robot>.yaml and "
                                          "params/controller_<robot>.yaml"),
        DeclareLaunchArgument("params_dir", default_value=os.path.join(os.getcwd(), "params"),
                              description="where the parameter files are"),
        DeclareLaunchArgument("layout", default_value="composed",
                              description="composed: simulator + controller in one process | "
                                          "separate"),
        DeclareLaunchArgument("trials", default_value="12",
                              description="trials the controller runs"),
        DeclareLaunchArgument("trial_directory", default_value="ilc_trials",
                              description="where the bags go"),
        DeclareLaunchArgument("store_directory", default_value="ilc_learner_store",
                              description="the learner's memory store"),
        DeclareLaunchArgument("learner_respawn_delay", default_value="2.0",
                              description="s before a learner that died is started again"),
        DeclareLaunchArgument("learner_respawns", default_value=str(LEARNER_RESTARTS),
                              description="how often a learner that died is started again, "
                                          "at most"),
        OpaqueFunction(function=_nodes),
    ])
