"""ament_python package nabi_estimation; executables install to lib/nabi_estimation so `ros2 run` finds them."""
from glob import glob

from setuptools import find_packages, setup

PACKAGE = "nabi_estimation"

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
    description=("NABi-2 state estimation: error-state EKF fusing IMU and leg kinematics (Bloesch et al. 2012), "
                 "proprioceptive contact detection, the kinematic baseline estimator, and the estimator node."),
    license="BSD-3-Clause",
    tests_require=["pytest"],
    entry_points={"console_scripts": [
        "estimator_node = nabi_estimation.estimator_node:main",
    ]},
)
