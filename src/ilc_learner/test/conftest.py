"""Let the package tests import ilc_learner straight from the source tree.

After `colcon build` the installed package is on PYTHONPATH anyway; this keeps
the pure-core tests runnable with nothing but numpy and scipy installed.
"""
import pathlib
import sys

PACKAGE_ROOT = pathlib.Path(__file__).resolve().parents[1]
if str(PACKAGE_ROOT) not in sys.path:
    sys.path.insert(0, str(PACKAGE_ROOT))

TEST_DIRECTORY = pathlib.Path(__file__).resolve().parent
if str(TEST_DIRECTORY) not in sys.path:  # law_cases.py, shared by the law tests
    sys.path.insert(0, str(TEST_DIRECTORY))
