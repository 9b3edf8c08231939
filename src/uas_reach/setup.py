"""ament_python package uas_reach; also pip-installable (editable) into the project venv."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "uas_reach"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={PACKAGE: ["config/*.yaml", "config/certificates/*.yaml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob(f"{PACKAGE}/config/*.yaml")),
        (f"share/{PACKAGE}/config/certificates", glob(f"{PACKAGE}/config/certificates/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    description="Zonotopes, intervals, linear and nonlinear reachability, tube collision checks and the reach node.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "uas-reach = uas_reach.reach_node:main",
            "reach_node = uas_reach.reach_node:main",
            "uas-certify = uas_reach.certificate:main_exit",
        ],
    },
)
