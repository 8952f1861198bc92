from setuptools import find_packages, setup

package_name = "ilc_controller"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="ILC developers",
    maintainer_email="dev@ilc.local",
    description=("Joint-space PD controller with a learned feedforward input, and the trial runner"
                 " that records trial bags."),
    license="Apache-2.0",
    extras_require={"test": ["pytest"]},
    entry_points={"console_scripts": [
        "controller = ilc_controller.controller_node:main",
        "trajectory_trials = ilc_controller.trajectory_trials_node:main"]},
)
