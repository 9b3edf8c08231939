"""`launch_plan SCENARIO [--duration S] [--out DIR] [--no-record]`: the plan of the `ros2 launch` files, as JSON.

Why an executable: `ros2 launch` runs launch files with the ROS installation's Python, which cannot always import
this project (here the ROS wheels live in a venv; on a machine with a ROS install beside the venv the interpreters
differ). The launch files in `share/uas_bringup/launch/` therefore run `lib/uas_bringup/launch_plan` — this module,
with the interpreter the nodes use — and turn what it prints into launch_ros `Node` actions. It prepares the run
folder exactly as `uas-launch` does (params.yaml from `launch_plan.params_document`, logs/, recording.mcap) and
lists the same processes (`launch_plan.plan_processes`) with the same namespaces, names and parameters; the only
additions are the clock's `wait_for_nodes` and `stop_time` (`launch_plan.clock_parameters_for_launch`), because
`ros2 launch` starts every process at once and ends when the clock exits.
Not carried over: scenario faults (SIGKILL of a process at a sim time) and the end-of-run report — `uas-launch`
does those; after a `ros2 launch` run, `uas-report <run folder>/recording.mcap` writes the report.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import Any

from uas_bringup.launch_plan import ROS_EXECUTABLES, clock_parameters_for_launch, plan_processes
from uas_bringup.launcher import prepare_run_dir
from uas_bringup.scenario import load_scenario
from uas_sim.ros_env import fastdds_profile_path


def launch_environment(base: dict[str, str] | None = None) -> dict[str, str]:
    """What the launch adds to each node's environment: loopback discovery and the Fast DDS profile unless the
    user chose otherwise (the same defaults as uas_sim.ros_env.ros_environment; the domain stays the user's)."""
    base = dict(os.environ if base is None else base)
    return {
        "ROS_AUTOMATIC_DISCOVERY_RANGE": base.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST"),
        "FASTRTPS_DEFAULT_PROFILES_FILE": base.get("FASTRTPS_DEFAULT_PROFILES_FILE", fastdds_profile_path()),
        "RMW_IMPLEMENTATION": base.get("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp"),
        "PYTHONUNBUFFERED": "1",
    }


def ros_launch_plan(scenario_name: str, duration: float | None = None, out: Path | None = None,
                    record: bool = True) -> dict[str, Any]:
    """Prepare the run folder and return the nodes to launch (JSON-able)."""
    scenario = load_scenario(scenario_name)
    duration = scenario.duration if duration is None else duration
    if not duration > 0:
        raise ValueError(f"duration: must be > 0, got {duration}")
    specs = plan_processes(scenario, record=record)
    run_dir, params_file = prepare_run_dir(scenario, out, specs, extra=clock_parameters_for_launch(specs, duration))
    nodes = []
    for spec in specs:
        package, executable = ROS_EXECUTABLES[spec.kind]
        nodes.append({"kind": spec.kind, "label": spec.label, "package": package, "executable": executable,
                      "name": spec.name, "namespace": spec.namespace, "parameters": [str(params_file.resolve())],
                      "remappings": []})
    return {"scenario": scenario.name, "duration": duration, "run_dir": str(run_dir.resolve()),
            "faults_not_injected": len(scenario.faults), "env": launch_environment(), "nodes": nodes}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="launch_plan", description=__doc__.splitlines()[0])
    parser.add_argument("scenario", help="packaged scenario name or YAML path")
    parser.add_argument("--duration", type=float, help="sim seconds (default: the scenario's)")
    parser.add_argument("--out", type=Path, help="run folder (default runs/<scenario>-<time>)")
    parser.add_argument("--no-record", action="store_true")
    args = parser.parse_args(argv)
    try:
        plan = ros_launch_plan(args.scenario, args.duration, args.out, record=not args.no_record)
    except ValueError as exc:
        print(f"launch_plan: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(plan))
    return 0


if __name__ == "__main__":
    sys.exit(main())
