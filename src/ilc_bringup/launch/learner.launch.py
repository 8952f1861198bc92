r"""The learner alone, for a robot of the user's own (its driver and controller started apart):

    ros2 launch ilc_bringup learner.launch.py scenario_file:=/abs/path/my_arm.yaml \
        store_directory:=/data/ilc_store trial_directory:=/data/ilc_trials namespace:=arm1

scenario_file is the learner's parameter file (its law, filters, certificate and the loop it
learns on: see the shipped params/*.yaml); store_directory its crash-safe memory store,
trial_directory where the controller's bags are (both "" for the node's defaults,
./ilc_learner_store and ./ilc_trials of its working directory). With namespace:=arm1 the
learner is /arm1/ilc_learner: it hears /arm1/trial_finished and serves
/arm1/ilc_learner/get_next_memory, what a controller in /arm1 asks (its learner.service is
relative). The file is checked before the node starts.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from ilc_bringup.launch_plans import learner_alone


def _nodes(context):
    node = learner_alone(LaunchConfiguration("scenario_file").perform(context),
                         LaunchConfiguration("store_directory").perform(context),
                         LaunchConfiguration("trial_directory").perform(context),
                         LaunchConfiguration("namespace").perform(context))
    return [Node(package=node.package, executable=node.executable, namespace=node.namespace,
                 parameters=[*node.parameter_files, *([node.settings] if node.settings else [])],
                 output="screen")]


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument("scenario_file",
                              description="the learner's scenario: a ROS 2 parameter file"),
        DeclareLaunchArgument("store_directory", default_value="",
                              description="the learner's memory store "
                                          "(default ./ilc_learner_store)"),
        DeclareLaunchArgument("trial_directory", default_value="",
                              description="where the trial bags are (default ./ilc_trials)"),
        DeclareLaunchArgument("namespace", default_value="",
                              description="the robot's namespace"),
        OpaqueFunction(function=_nodes),
    ])
