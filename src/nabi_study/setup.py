"""ament_python package nabi_study: the dissertation's offline studies (no ROS at run time)."""
from setuptools import find_packages, setup

PACKAGE = "nabi_study"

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
    description="Offline studies of the dissertation, ROS-free: the chapter 6 jumping-energetics Monte Carlo.",
    license="BSD-3-Clause",
    tests_require=["pytest"],
    entry_points={"console_scripts": [
        "energetics = nabi_study.energetics_cli:main",
    ]},
)
