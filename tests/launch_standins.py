"""Stand-ins for the parts of `launch` / `launch_ros` the project's launch files use (neither is installable here).

They follow the documented behaviour: `DeclareLaunchArgument` (defaults, overridden by `name:=value` arguments,
global to included files), `LaunchConfiguration(...).perform(context)`, `OpaqueFunction` (called with the context,
returns actions), `IncludeLaunchDescription(PythonLaunchDescriptionSource(path), launch_arguments=...)`, and
launch_ros `Node`, whose arguments are recorded and turned into the command line launch_ros builds:
`<prefix>/lib/<package>/<executable> --ros-args -r __node:=NAME -r __ns:=NS [-r FROM:=TO]... --params-file FILE...`.
"""

from __future__ import annotations

import runpy
import sys
import types
from pathlib import Path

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
