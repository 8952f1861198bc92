"""The workspace as a user meets it: packages in the ament index, executables
where `ros2 run` looks for them, and a setup script that rebuilds what changed."""

import os
import pathlib
import shutil
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ElementTree

import pytest
from ament_index_python.packages import get_package_prefix, get_package_share_directory

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGES = ("ilc_msgs", "ilc_formats", "ilc_core", "ilc_ros", "sim_bridge", "ilc_controller",
            "ilc_learner", "ilc_bringup")

# Every executable a package installs, and how to check that it starts:
# a command line tool (arguments, text) must exit 0 printing the text;
# a node (its node name) must join the ROS graph and stop cleanly on Ctrl-C.
EXECUTABLES = {
    "ilc_formats": {},
    "ilc_core": {"ilc": (["--help"], "usage: ilc")},
    "ilc_ros": {},
    "ilc_learner": {"learner": "ilc_learner"},
    "sim_bridge": {"simulator": "sim_bridge"},
    "ilc_controller": {"controller": "ilc_controller",
                       "trajectory_trials": "ilc_trajectory_trials"},
    "ilc_bringup": {"sim_and_controller": "ilc_controller"},
}
# What a node needs to start (the controller has no robot of its own: a robot's parameter file;
# the learner learns a scenario).
NODE_ARGUMENTS = {
    "controller": ["--params-file", str(ROOT / "params" / "controller_oh_1988.yaml")],
    "trajectory_trials": ["--params-file",
                          str(ROOT / "params" / "trajectory_trials_oh_1988.yaml")],
    "learner": ["--params-file", str(ROOT / "params" / "oh_bien_suh_1988_two_link.yaml"),
                "-p", f"store.directory:={tempfile.mkdtemp(prefix='ilc_learner_store_')}"],
    "sim_and_controller": ["--params-file", str(ROOT / "params" / "sim_oh_1988.yaml"),
                           "--params-file", str(ROOT / "params" / "controller_oh_1988.yaml")]}


def executable_path(package, name):
    """Where `ros2 run <package> <name>` finds it: <prefix>/lib/<package>/<name>."""
    return pathlib.Path(get_package_prefix(package)) / "lib" / package / name


@pytest.mark.parametrize("package", PACKAGES)
def test_package_is_in_the_ament_index_with_a_format_3_manifest(package):
    share = pathlib.Path(get_package_share_directory(package))
    manifest = ElementTree.parse(share / "package.xml").getroot()
    assert manifest.get("format") == "3"
    assert manifest.findtext("name") == package
    build_type = manifest.find("export/build_type").text
    assert build_type == ("ament_cmake" if package == "ilc_msgs" else "ament_python")


@pytest.mark.parametrize("package", sorted(EXECUTABLES))
def test_installed_executables_are_exactly_the_declared_ones(package):
    lib = pathlib.Path(get_package_prefix(package)) / "lib" / package
    installed = sorted(path.name for path in lib.iterdir()) if lib.is_dir() else []
    assert installed == sorted(EXECUTABLES[package])


@pytest.mark.parametrize("package,name", [(package, name) for package, names in EXECUTABLES.items()
                                          for name in names])
def test_executable_starts_the_way_ros2_run_starts_it(package, name, ros_env, ros_processes):
    path = executable_path(package, name)
    assert path.is_file() and os.access(path, os.X_OK), f"{path} is not an executable file"
    how = EXECUTABLES[package][name]
    if not isinstance(how, str):
        arguments, expected = how
        result = subprocess.run([str(path), *arguments], env=ros_env, capture_output=True,
                                text=True, timeout=60)
        assert result.returncode == 0, result.stderr
        assert expected in result.stdout
        return
    process = ros_processes.start(package, name, *NODE_ARGUMENTS.get(name, ()))
    import rclpy
    from rclpy.node import Node
    context = rclpy.context.Context()
    rclpy.init(context=context, domain_id=int(ros_env["ROS_DOMAIN_ID"]))
    try:
        probe = Node("executable_probe", context=context)
        # wait for this very node: discovery data of an earlier test on the same domain id
        # can linger for a moment, and a signal sent while the executable still imports
        # would test Python's start-up, not the node
        deadline = time.monotonic() + 30
        joined = False
        while time.monotonic() < deadline and process.poll() is None:
            joined = how in probe.get_node_names()
            if joined:
                break
            time.sleep(0.2)
        assert joined, f"{name} never joined the graph as {how!r}"
    finally:
        context.try_shutdown()
    code, output = ros_processes.stop(process)
    assert code == 0, output


def run_setup(workspace, env):
    result = subprocess.run(["bash", "scripts/setup.sh"], cwd=workspace, env=env,
                            capture_output=True, text=True, timeout=900)
    assert result.returncode == 0, result.stderr
    return result.stderr


def python_in_workspace(workspace, env, code):
    result = subprocess.run(["bash", "-c",
                             f"set +u; source install/setup.bash; python -c '{code}'"],
                            cwd=workspace, env=env, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    return result.stdout.strip()


@pytest.mark.slow
def test_setup_rebuilds_a_changed_message_and_works_on_a_sourced_ros(tmp_path):
    """A message change rebuilds on the next run, an unchanged tree does not;
    and the same script builds against an already sourced ROS (system mode),
    here played by this venv's underlay the way /opt/ros/jazzy plays it."""
    workspace = tmp_path / "ws"
    (workspace / "src").mkdir(parents=True)
    for name in ("scripts", "requirements.txt", "constraints.txt"):
        source = ROOT / name
        (shutil.copytree if source.is_dir() else shutil.copy)(source, workspace / name)
    shutil.copytree(ROOT / "src" / "ilc_msgs", workspace / "src" / "ilc_msgs")
    venv = pathlib.Path(sys.prefix)
    fresh_shell = {key: value for key, value in os.environ.items()
                   if not key.startswith(("AMENT_", "CMAKE_", "COLCON_", "ROS_")) and
                   key not in ("PYTHONPATH", "LD_LIBRARY_PATH", "_ROS_WHEELS_BOOTSTRAP_COMPLETE")}
    fresh_shell["PATH"] = os.pathsep.join(part for part in fresh_shell["PATH"].split(os.pathsep)
                                          if not part.startswith(str(venv)))

    pip_mode = dict(fresh_shell, ILC_VENV=str(venv))
    log = run_setup(workspace, pip_mode)
    assert "colcon build" in log and "installing pinned packages" not in log
    has_label = ("from ilc_msgs.msg import FrequencyBand; "
                 "print(hasattr(FrequencyBand(), \"label\"))")
    assert python_in_workspace(workspace, pip_mode, has_label) == "False"

    message = workspace / "src" / "ilc_msgs" / "msg" / "FrequencyBand.msg"
    message.write_text(message.read_text() + "string label\n")
    sourced_ros = dict(fresh_shell, ROS_DISTRO="jazzy", AMENT_PREFIX_PATH=str(venv),
                       CMAKE_PREFIX_PATH=str(venv),
                       PATH=os.pathsep.join([str(venv / "bin"), fresh_shell["PATH"]]))
    log = run_setup(workspace, sourced_ros)
    assert "system mode" in log and "colcon build" in log
    assert python_in_workspace(workspace, sourced_ros, has_label) == "True"

    log = run_setup(workspace, sourced_ros)
    assert "workspace up to date" in log and "colcon build" not in log


def test_a_fresh_shell_needs_only_the_install_setup_script():
    """README: later shells only `source install/setup.bash`; the pip-installed
    ROS underlay, the custom messages and the `ilc` command all come with it."""
    script = ("source install/setup.bash && ilc --version && "
              "python -c 'from ilc_msgs.msg import FeedforwardMemory; import rclpy; "
              "print(\"imports ok\")'")
    result = subprocess.run(["env", "-i", "HOME=" + os.environ.get("HOME", "/root"),
                             "PATH=/usr/bin:/bin", "bash", "--norc", "-c", script],
                            cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    assert "ilc 0.1.0" in result.stdout and "imports ok" in result.stdout
