from setuptools import find_packages, setup

package_name = "ilc_core"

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
    description=("ROS-free ILC engine: filters, laws, certificates, plant models, scenarios, "
                 "trial bags, the ilc command."),
    license="Apache-2.0",
    extras_require={"test": ["pytest"]},
    entry_points={"console_scripts": ["ilc = ilc_core.cli:main"]},
)
