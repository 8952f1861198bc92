r"""A learning run on a full ROS 2 install: the simulator, the controller and the learner.

    ros2 launch ilc_bringup learning_run.launch.py scenario:=deluca_paesano_ulivi_1989
    ros2 launch ilc_bringup learning_run.launch.py layout:=separate trials:=12 namespace:=arm1 \
        run_directory:=/tmp/run1 overrides:="law.gain=0.5"

The run ``ilc run`` makes of the same arguments, planned by the same code
(ilc_bringup.launch_plans.learning_run: run_plan.plan_new_run, RunPlan.write, RunPlan.processes):
scenario names params_dir/<scenario>.yaml (or is a .yaml path), its scenario.robot the robot's
sim_<robot>.yaml and controller_<robot>.yaml (beside it, else in the shipped params); the run's
parameter files are written into run_directory/params/ (default: a new runs/<scenario>-<time>/
under the working directory), its bags go to run_directory/trials/, the store to
run_directory/store/. ``ilc run`` does the same from a shell, and prints the table and the
plots. A learner that dies is started again after learner_respawn_delay s, at most
learner_respawns times (as ``ilc run`` does): it goes on from its crash-safe store, and the
controller (learner.fallback wait) asks it again meanwhile. A simulator or controller that exits
shuts the launch down (as it stops ``ilc run``); ``ilc run --resume <run_directory>`` goes on.
"""

import pathlib

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction, Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from ilc_bringup.config_files import installed_params_directory, shipped_params_directory
from ilc_bringup.launch_plans import (LearningRunRequest, learning_run, override_list,
                                      trial_count_of)
from ilc_bringup.run_plan import LEARNER_RESTARTS


def _argument(context, name):
    return LaunchConfiguration(name).perform(context)


def _nodes(context):
    request = LearningRunRequest(
        scenario=_argument(context, "scenario"),
        params_directory=pathlib.Path(_argument(context, "params_dir")),
        layout=_argument(context, "layout"), trials=trial_count_of(_argument(context, "trials")),
        run_directory=_argument(context, "run_directory"), robot=_argument(context, "robot"),
        overrides=tuple(override_list(_argument(context, "overrides"))),
        namespace=_argument(context, "namespace"))
    plan, processes = learning_run(request)
    respawn = {"respawn": True,
               "respawn_delay": float(_argument(context, "learner_respawn_delay")),
               "respawn_max_retries": int(_argument(context, "learner_respawns"))}

    def required(spec):
        # as ilc run: a simulator or controller that dies stops the run (--resume goes on)
        return {"on_exit": Shutdown(reason=f"{spec.name} exited; the run cannot go on without "
                                           f"it (ilc run --resume {plan.directory} goes on)")}
    # each process as ilc run starts it: the same executable, the same files in the same order
    return [Node(package=spec.package, executable=spec.executable, namespace=spec.namespace,
                 parameters=spec.parameter_files(), output="screen",
                 **(respawn if spec.restartable else required(spec)))
            for spec in processes]


def generate_launch_description():
    shipped = installed_params_directory() or shipped_params_directory()
    return LaunchDescription([
        DeclareLaunchArgument("scenario", default_value="deluca_paesano_ulivi_1989",
                              description="params_dir/<scenario>.yaml, or a .yaml file: the "
                                          "learner's scenario"),
        DeclareLaunchArgument("robot", default_value="",
                              description="sim_<robot>.yaml and controller_<robot>.yaml; "
                                          "default: the scenario's scenario.robot"),
        DeclareLaunchArgument("params_dir", default_value=str(shipped),
                              description="where scenario names are looked up (default: the "
                                          "installed share/ilc_bringup/params)"),
        DeclareLaunchArgument("layout", default_value="composed",
                              description="composed: simulator + controller in one process | "
                                          "separate"),
        DeclareLaunchArgument("trials", default_value="",
                              description="trials the controller runs (default: "
                                          "scenario.trials)"),
        DeclareLaunchArgument("run_directory", default_value="",
                              description="the run's directory: params/, trials/, store/ "
                                          "(default: a new runs/<scenario>-<time>/ here)"),
        DeclareLaunchArgument("overrides", default_value="",
                              description="scenario parameters NAME=VALUE separated by ';' "
                                          "(ilc run --set)"),
        DeclareLaunchArgument("namespace", default_value="",
                              description="the robot's namespace (every node of the run in it)"),
        DeclareLaunchArgument("learner_respawn_delay", default_value="2.0",
                              description="s before a learner that died is started again"),
        DeclareLaunchArgument("learner_respawns", default_value=str(LEARNER_RESTARTS),
                              description="how often a learner that died is started again, "
                                          "at most"),
        OpaqueFunction(function=_nodes),
    ])
