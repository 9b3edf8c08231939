"""The `ros2 launch` files start what `uas-launch` starts: same nodes, namespaces, names, parameters and remaps.

`launch` / `launch_ros` are not installable here, so each launch file is executed with small stand-ins of the parts
it uses (written below, following their documented behaviour): `DeclareLaunchArgument` (defaults, overridden by
`name:=value` arguments, global to included files), `LaunchConfiguration(...).perform(context)`, `OpaqueFunction`
(called with the context, returns actions), `IncludeLaunchDescription(PythonLaunchDescriptionSource(path),
launch_arguments=...)`, and launch_ros `Node`, whose arguments are recorded and turned into the command line
launch_ros builds: `<prefix>/lib/<package>/<executable> --ros-args -r __node:=NAME -r __ns:=NS [-r FROM:=TO]...
--params-file FILE...`. The launch file itself runs `lib/uas_bringup/launch_plan` (the real one, in this venv).
"""

from __future__ import annotations

import os
import runpy
import sys
import types
from pathlib import Path

import pytest
import yaml

from uas_bringup.launch_plan import EXECUTABLES, ROS_EXECUTABLES, params_document, plan_processes
from uas_bringup.scenario import load_scenario

PREFIX = Path(sys.prefix)
LAUNCH_DIR = PREFIX / "share" / "uas_bringup" / "launch"   # where setup.sh installs them (symlink to src/)


class Context:
    def __init__(self, arguments: dict[str, str]) -> None:
        self.launch_configurations = dict(arguments)


class LaunchConfiguration:
    def __init__(self, name: str) -> None:
        self.name = name

    def perform(self, context: Context) -> str:
        return context.launch_configurations[self.name]


class Action:
    def __init__(self, *args, **kwargs) -> None:
        self.args, self.kwargs = args, kwargs


class DeclareLaunchArgument(Action):
    pass


class OpaqueFunction(Action):
    pass


class LogInfo(Action):
    pass


class Shutdown(Action):
    pass


class PythonLaunchDescriptionSource(Action):
    pass


class IncludeLaunchDescription(Action):
    pass


class Node(Action):
    pass


class LaunchDescription:
    def __init__(self, entities) -> None:
        self.entities = list(entities)


def _stand_in_modules(monkeypatch) -> None:
    modules = {
        "launch": {"LaunchDescription": LaunchDescription},
        "launch.actions": {"DeclareLaunchArgument": DeclareLaunchArgument, "OpaqueFunction": OpaqueFunction,
                           "LogInfo": LogInfo, "Shutdown": Shutdown,
                           "IncludeLaunchDescription": IncludeLaunchDescription},
        "launch.substitutions": {"LaunchConfiguration": LaunchConfiguration},
        "launch.launch_description_sources": {"PythonLaunchDescriptionSource": PythonLaunchDescriptionSource},
        "launch_ros": {},
        "launch_ros.actions": {"Node": Node},
    }
    for name, attrs in modules.items():
        module = types.ModuleType(name)
        module.__dict__.update(attrs)
        monkeypatch.setitem(sys.modules, name, module)


def visit(description: LaunchDescription, context: Context) -> list[Action]:
    """Launch's evaluation order: declarations set defaults (a command-line value wins), includes set their
    launch_arguments and are visited, opaque functions are called; returns every leaf action."""
    out: list[Action] = []
    for entity in description.entities:
        if isinstance(entity, DeclareLaunchArgument):
            context.launch_configurations.setdefault(entity.args[0], entity.kwargs["default_value"])
        elif isinstance(entity, IncludeLaunchDescription):
            context.launch_configurations.update(dict(entity.kwargs.get("launch_arguments", ())))
            out += visit(load(entity.args[0].args[0]), context)
        elif isinstance(entity, OpaqueFunction):
            out += visit(LaunchDescription(entity.kwargs["function"](context)), context)
        else:
            out.append(entity)
    return out


def load(path: str | Path) -> LaunchDescription:
    return runpy.run_path(str(path))["generate_launch_description"]()


def command_line(node: Node) -> list[str]:
    """The command launch_ros builds for a Node (package executable, name, namespace, remaps, params files)."""
    k = node.kwargs
    argv = [str(PREFIX / "lib" / k["package"] / k["executable"]), "--ros-args", "-r", f"__node:={k['name']}",
            "-r", f"__ns:={k['namespace']}"]
    for src, dst in k.get("remappings") or []:
        argv += ["-r", f"{src}:={dst}"]
    for p in k.get("parameters") or []:
        argv += ["--params-file", p]
    return argv


def launch(monkeypatch, tmp_path, file: str, **arguments: str) -> tuple[list[Action], Path]:
    _stand_in_modules(monkeypatch)
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(PREFIX))   # what .venv/setup.bash sets
    run_dir = tmp_path / "run"
    actions = visit(load(LAUNCH_DIR / file), Context({"run_dir": str(run_dir), **arguments}))
    return actions, run_dir


def _remaps(argv: list[str]) -> set[str]:
    return {argv[i + 1] for i, a in enumerate(argv) if a == "-r"}


@pytest.mark.parametrize(("file", "arguments", "scenario", "duration"), [
    ("airport.launch.py", {}, "airport", None),
    ("airport.launch.py", {"scenario": "busy_airport", "duration": "42"}, "busy_airport", 42.0),
    ("large_area.launch.py", {"duration": "30"}, "large_area", 30.0),
    ("agent_failure.launch.py", {}, "agent_failure", None),
    ("busy_airport.launch.py", {}, "busy_airport", None),
])
def test_launch_file_starts_the_plan_of_uas_launch(monkeypatch, tmp_path, file, arguments, scenario, duration):
    actions, run_dir = launch(monkeypatch, tmp_path, file, **arguments)
    sc = load_scenario(scenario)
    duration = sc.duration if duration is None else duration
    specs = plan_processes(sc)
    nodes = [a for a in actions if isinstance(a, Node)]
    assert [(n.kwargs["namespace"], n.kwargs["name"]) for n in nodes] == [(s.namespace, s.name) for s in specs]
    params_files = {p for n in nodes for p in n.kwargs["parameters"]}
    assert params_files == {str((run_dir / "params.yaml").resolve())}
    for spec, node in zip(specs, nodes, strict=True):
        package, executable = ROS_EXECUTABLES[spec.kind]
        assert (node.kwargs["package"], node.kwargs["executable"]) == (package, executable)
        argv = command_line(node)
        # the same program uas-launch starts (its console script), with the same remaps and params file
        lib_script, bin_script = Path(argv[0]), PREFIX / "bin" / EXECUTABLES[spec.kind]
        assert lib_script.is_file() and bin_script.is_file()
        assert _entry_point(lib_script) == _entry_point(bin_script)
        assert _remaps(argv) == _remaps(spec.ros_args(next(iter(params_files))))
        assert node.kwargs["additional_env"]["ROS_AUTOMATIC_DISCOVERY_RANGE"] == os.environ.get(
            "ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        stops_the_launch = node.kwargs.get("on_exit")
        assert isinstance(stops_the_launch, Shutdown) == (spec.kind == "clock")
    # parameters: uas-launch's params file, plus only the clock's two launch parameters
    written = yaml.safe_load((run_dir / "params.yaml").read_text())
    expected = params_document(sc, specs, recording=str((run_dir / "recording.mcap").resolve()))
    clock = written["/clock"]["ros__parameters"]
    assert clock.pop("stop_time") == pytest.approx(duration)
    assert clock.pop("wait_for_nodes").split() == [s.fqn for s in specs if s.kind != "clock"]
    assert written == expected
    faults = [a for a in actions if isinstance(a, LogInfo) and "fault" in a.kwargs["msg"]]
    assert bool(faults) == bool(sc.faults)   # said, not silently dropped


def _entry_point(script: Path) -> str:
    """`module:function` a console script runs (pip's bin/ scripts and our lib/ scripts both import it)."""
    for line in script.read_text().splitlines():
        if line.startswith("from ") and " import " in line:
            module, func = line[5:].split(" import ")
            return f"{module.strip()}:{func.strip()}"
    raise AssertionError(f"{script}: no entry point import")


def test_an_invalid_scenario_fails_the_launch_with_the_reason(monkeypatch, tmp_path):
    with pytest.raises(RuntimeError, match="no_such_scenario"):
        launch(monkeypatch, tmp_path, "airport.launch.py", scenario="no_such_scenario")


def test_record_false_leaves_the_recorder_out(monkeypatch, tmp_path):
    actions, _ = launch(monkeypatch, tmp_path, "airport.launch.py", record="false", duration="5")
    assert "recorder" not in {a.kwargs["name"] for a in actions if isinstance(a, Node)}
