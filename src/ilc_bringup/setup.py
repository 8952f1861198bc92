from glob import glob

from setuptools import find_packages, setup

package_name = "ilc_bringup"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/launch", glob("launch/*.launch.py")),
        # the shipped parameter files (the workspace's params/ links here): scenarios, robots and
        # the scenarios' variants, found by the launch files and `ilc run` in an install too
        ("share/" + package_name + "/params", glob("params/*.yaml")),
        ("share/" + package_name + "/params/variants", glob("params/variants/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="ILC developers",
    maintainer_email="dev@ilc.local",
    description="A learning run: simulator and controller composed, launch files, ilc run.",
    license="Apache-2.0",
    extras_require={"test": ["pytest"]},
    entry_points={
        "console_scripts": ["sim_and_controller = ilc_bringup.sim_and_controller:main"],
        # `ilc run`: a subcommand of the core's ilc command, found by this entry point group
        "ilc.commands": ["run = ilc_bringup.run_command"],
    },
)
