"""ament_python package nabi_testing: helpers shared by the other packages' tests and benchmarks."""
from setuptools import find_packages, setup

PACKAGE = "nabi_testing"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
    ],
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="NABi-2 stack maintainers",
    maintainer_email="maintainers@nabi-stack.org",
    description="Test helpers of the NABi-2 stack, declared as a test dependency by the packages that use them: "
                "graph processes and ROS domains, the bringup graph helpers, the manifest check and the "
                "ROS-isolation check of the cores.",
    license="BSD-3-Clause",
    tests_require=["pytest"],
)
