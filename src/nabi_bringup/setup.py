"""ament_python package nabi_bringup; executables install to lib/nabi_bringup so `ros2 run` finds them."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = "nabi_bringup"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob("config/*.yaml") + glob("config/*.json")),
        (f"share/{PACKAGE}/config/robot", glob("config/robot/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="NABi-2 stack maintainers",
    maintainer_email="maintainers@nabi-stack.org",
    description=("NABi-2 bringup: Python start scripts for the simulated and the real robot graph, "
                 "YAML configuration, teleop, MCAP recording and analysis tools."),
    license="BSD-3-Clause",
    tests_require=["pytest"],
    entry_points={"console_scripts": [
        "recorder = nabi_bringup.recorder:main",
        "teleop = nabi_bringup.teleop:main",
    ]},
)
