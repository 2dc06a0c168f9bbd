"""ament_python package nabi_control; executables install to lib/nabi_control so `ros2 run` finds them."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = "nabi_control"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="NABi-2 stack maintainers",
    maintainer_email="maintainers@nabi-stack.org",
    description=("NABi-2 gait control: the trampoline state machine over a virtual robot, balance, pronking, "
                 "directional pronking and walking controllers, and the gait controller node."),
    license="BSD-3-Clause",
    tests_require=["pytest"],
    entry_points={"console_scripts": [
        "gait_controller = nabi_control.gait_controller_node:main",
    ]},
)
