from setuptools import find_packages, setup

package_name = "ilc_learner"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("bin", ["bin/ilc"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="ILC developers",
    maintainer_email="dev@ilc.local",
    description="Iterative learning control for robot arms: the ILC engine, the learner node and the ilc command.",
    license="Apache-2.0",
    extras_require={"test": ["pytest"]},
    entry_points={
        "console_scripts": [
            "ilc = ilc_learner.cli:main",
        ],
    },
)
