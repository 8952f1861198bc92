from setuptools import find_packages, setup

package_name = "ilc_formats"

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
    description="ROS 2 data formats in plain Python: JointState CDR codec, stamps, "
                "parameter files and tables.",
    license="Apache-2.0",
    extras_require={"test": ["pytest"]},
)
