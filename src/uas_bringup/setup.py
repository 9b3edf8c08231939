"""ament_python package uas_bringup; also pip-installable (editable) into the project venv."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "uas_bringup"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={PACKAGE: ["scenarios/*.yaml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/scenarios", glob(f"{PACKAGE}/scenarios/*.yaml")),
        (f"share/{PACKAGE}/launch", glob("launch/*.launch.py")),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    description="The system assembled: scenarios, process launcher, run monitor, reports, campaigns.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "uas-launch = uas_bringup.launcher:main",
            "uas-compose = uas_bringup.compose:main",
            "uas-campaign = uas_bringup.campaign:main",
            "uas-report = uas_bringup.report_figures:main",
            "launch_plan = uas_bringup.ros_launch:main",
        ],
    },
)
