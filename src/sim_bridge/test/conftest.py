"""Let the physics tests import sim_bridge straight from the source tree.

After `colcon build` the installed package is on PYTHONPATH anyway; this keeps
the physics-core tests runnable with numpy, scipy and pybullet only (no ROS).
"""
import pathlib
import sys

PACKAGE_ROOT = pathlib.Path(__file__).resolve().parents[1]
if str(PACKAGE_ROOT) not in sys.path:
    sys.path.insert(0, str(PACKAGE_ROOT))
