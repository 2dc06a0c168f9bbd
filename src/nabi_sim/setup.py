"""ament_python package nabi_sim; executables install to lib/nabi_sim so `ros2 run` finds them."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = "nabi_sim"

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
    description=("NABi-2 MuJoCo simulation: the physics and actuator core and the node that stands in "
                 "for the hardware managers."),
    license="BSD-3-Clause",
    tests_require=["pytest"],
    entry_points={"console_scripts": [
        "sim_node = nabi_sim.sim_node:main",
        "hold_peer = nabi_sim.tools.hold_peer:main",
        "hil_world = nabi_sim.hil_world_node:main",
        "hil_world_plain = nabi_sim.core.hil_world:main",
    ]},
)
