"""ament_python package nabi_hw; executables install to lib/nabi_hw so `ros2 run` finds them."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = "nabi_hw"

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
    description=("NABi-2 hardware managers: BEAR actuator bus and VN-100 IMU protocol cores, serial drivers, "
                 "byte-level device emulators, and the nodes that own them."),
    license="BSD-3-Clause",
    tests_require=["pytest"],
    entry_points={"console_scripts": [
        "bear_manager = nabi_hw.nodes.bear_manager:main",
        "imu_manager = nabi_hw.nodes.imu_manager:main",
        "nabi_bear_emulator = nabi_hw.emulators.bear:main",
        "nabi_vn100_emulator = nabi_hw.emulators.vn100:main",
    ]},
)
