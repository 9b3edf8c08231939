"""`ros2 launch uas_bringup airport.launch.py [scenario:=airport] [duration:=S] [record:=true] [run_dir:=DIR]`.

The same run as `uas-launch SCENARIO --duration S`: the recorder, traffic, planner, reach, one agent per vehicle and
the clock, each its own process, with the namespaces, node names and parameters of uas-launch's plan
(uas_bringup.launch_plan). The plan comes from `lib/uas_bringup/launch_plan` (uas_bringup/ros_launch.py), run with
the interpreter of the nodes, because the Python running this file may not import the project. The clock holds
time until every other node is up and exits at `duration`; its exit ends the launch (all nodes get SIGINT, the
recorder closes the bag). Run folder: `run_dir` (default runs/<scenario>-<time>/, as uas-launch).
Only launch / launch_ros / ament_index_python and the standard library are imported here.
"""

import json
import os
import subprocess

from ament_index_python.packages import get_package_prefix
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, LogInfo, OpaqueFunction, Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

PACKAGE = "uas_bringup"
DEFAULT_SCENARIO = "airport"


def run_plan(scenario: str, duration: str, record: str, run_dir: str) -> dict:
    """The launch plan printed by lib/uas_bringup/launch_plan (it also writes the run folder)."""
    argv = [os.path.join(get_package_prefix(PACKAGE), "lib", PACKAGE, "launch_plan"), scenario]
    if duration:
        argv += ["--duration", duration]
    if run_dir:
        argv += ["--out", run_dir]
    if record.lower() in ("false", "0", "no"):
        argv.append("--no-record")
    done = subprocess.run(argv, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(argv)} failed: {done.stderr.strip() or done.stdout.strip()}")
    return json.loads(done.stdout)


def launch_nodes(context, *_args, **_kwargs):
    plan = run_plan(*(LaunchConfiguration(k).perform(context) for k in ("scenario", "duration", "record", "run_dir")))
    actions = [LogInfo(msg=f"[uas] scenario {plan['scenario']!r} for {plan['duration']} s, run folder "
                           f"{plan['run_dir']}")]
    if plan["faults_not_injected"]:
        actions.append(LogInfo(msg=f"[uas] {plan['faults_not_injected']} scenario fault(s) are injected only by "
                                   "uas-launch; not here"))
    for node in plan["nodes"]:
        clock = node["kind"] == "clock"
        actions.append(Node(
            package=node["package"], executable=node["executable"], name=node["name"],
            namespace=node["namespace"], parameters=node["parameters"],
            remappings=[tuple(r) for r in node["remappings"]], additional_env=plan["env"], output="screen",
            on_exit=Shutdown(reason="the clock reached the run's duration") if clock else None))
    return actions


def generate_launch_description() -> LaunchDescription:
    return LaunchDescription([
        DeclareLaunchArgument("scenario", default_value=DEFAULT_SCENARIO,
                              description="packaged scenario name (airport, busy_airport, large_area, "
                                          "agent_failure) or scenario YAML path"),
        DeclareLaunchArgument("duration", default_value="", description="sim seconds (default: the scenario's)"),
        DeclareLaunchArgument("record", default_value="true", description="record every topic into the run folder"),
        DeclareLaunchArgument("run_dir", default_value="", description="run folder (default runs/<scenario>-<time>)"),
        OpaqueFunction(function=launch_nodes),
    ])
