"""ament_python package uas_controller; also pip-installable (editable) into the project venv."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "uas_controller"

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={PACKAGE: ["config/*.yaml", "specs/*.props"]},
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", glob(f"{PACKAGE}/config/*.yaml")),
    ],
    install_requires=["setuptools"],
    zip_safe=False,
    description="Potential-function low-level controller, moving carrot, agent mode machine and the agent node.",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "uas-agent = uas_controller.agent_node:main",
            "agent_node = uas_controller.agent_node:main",
            "uas-verify = uas_controller.verify:main",
        ],
    },
)
