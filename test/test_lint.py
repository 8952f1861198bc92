"""flake8 over the whole workspace, with the configuration in .flake8 (ROS 2's 99 columns), as
every ros2/examples package runs ament_flake8 in its tests."""

import pathlib
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
CHECKED = ("src", "test", "bench", "scripts", "conftest.py")


def test_flake8_reports_nothing():
    run = subprocess.run([sys.executable, "-m", "flake8", *CHECKED], cwd=ROOT,
                         capture_output=True, text=True, timeout=600)
    findings = run.stdout.strip().splitlines()
    assert run.returncode == 0 and not findings, (
        f"flake8 found {len(findings)} problem(s):\n" + "\n".join(findings[:200]) + run.stderr)
