r"""The controller alone, on the user's own robot file (for a robot whose driver publishes
joint_states and takes effort_commands: the simulator's part in a learning run):

    ros2 launch ilc_bringup controller.launch.py controller_file:=/abs/path/controller_arm.yaml \
        trial_directory:=/data/ilc_trials namespace:=arm1

controller_file says the robot (joints, sample period, feedback law and gains, reference,
limits: see the shipped params/controller_*.yaml), trial_directory where the bags go ("" for the
file's or the node's default). With namespace:=arm1 the controller is /arm1/ilc_controller: it
subscribes /arm1/joint_states, publishes /arm1/effort_commands and /arm1/trial_finished, and asks
/arm1/ilc_learner/get_next_memory and /arm1/sim_bridge/reset (learner.service and reset.service
are relative names). The file is checked before the node starts.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from ilc_bringup.launch_plans import controller_alone


def _nodes(context):
    node = controller_alone(LaunchConfiguration("controller_file").perform(context),
                            LaunchConfiguration("trial_directory").perform(context),
                            LaunchConfiguration("namespace").perform(context))
    return [Node(package=node.package, executable=node.executable, namespace=node.namespace,
                 parameters=[*node.parameter_files, *([node.settings] if node.settings else [])],
                 output="screen")]


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument("controller_file",
                              description="the robot's controller parameter file"),
        DeclareLaunchArgument("trial_directory", default_value="",
                              description="where the trial bags go (default: the file's, else "
                                          "./ilc_trials)"),
        DeclareLaunchArgument("namespace", default_value="",
                              description="the robot's namespace"),
        OpaqueFunction(function=_nodes),
    ])
