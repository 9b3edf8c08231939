"""ament_python package uas_sim; also pip-installable (editable) into the project venv."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "uas_sim"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={PACKAGE: ["config/*.yaml", "config/*.xml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob(f"{PACKAGE}/config/*.yaml") + glob(f"{PACKAGE}/config/*.xml")),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    description=(
        "Quadrotor dynamics, flatness tracking controller, disturbances, vehicle backends (sim, "
        "MAVLink), piloted-aircraft traffic, scenarios, launcher and reports."
    ),
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "uas-topic = uas_sim.topic_tool:main",
            "topic_tool = uas_sim.topic_tool:main",
            "uas-demo = uas_sim.demo:main",
            "uas-clock = uas_sim.clock_node:main",
            "clock_node = uas_sim.clock_node:main",
            "uas-traffic = uas_sim.traffic.traffic_node:main",
            "traffic_node = uas_sim.traffic.traffic_node:main",
            "uas-record = uas_sim.recorder_node:main",
            "recorder_node = uas_sim.recorder_node:main",
            "uas-replay = uas_sim.replay_node:main",
            "replay_node = uas_sim.replay_node:main",
        ],
    },
)
