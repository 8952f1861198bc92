"""Let the package tests import ilc_core (and ilc_formats, below it) straight from the source tree.

After `colcon build` the installed packages are on PYTHONPATH anyway; this keeps
the pure-core tests runnable with nothing but numpy, scipy, PyYAML and rosbags installed.
"""
import pathlib
import sys

SOURCE = pathlib.Path(__file__).resolve().parents[2]
for package_root in (SOURCE / "ilc_core", SOURCE / "ilc_formats"):
    if str(package_root) not in sys.path:
        sys.path.insert(0, str(package_root))

TEST_DIRECTORY = pathlib.Path(__file__).resolve().parent
if str(TEST_DIRECTORY) not in sys.path:  # law_cases.py, shared by the law tests
    sys.path.insert(0, str(TEST_DIRECTORY))
