"""Node parameters that do what they say: read-only unless the node applies a change at run time.

Why: a parameter declared plainly accepts `ros2 param set` and answers "successful" even when the node read it once
at start (a timer period, an id, a model built from it) — the value changes in the parameter server and nothing
else does. Every node declares its parameters through this module instead:
- fixed parameters get a read-only descriptor: rclpy refuses a set ("Trying to set a read-only parameter") and
  `ros2 param describe` says "fixed at start";
- run-time parameters (the few a node reads at every use) get an on-set callback that checks the type, validates
  the whole configuration with the new values (the config dataclass's own checks, so the refusal reason names the
  field and the rule) and, only after rclpy accepted the set, hands the new configuration to the node.
Descriptions come from the config dataclass's field comments, so `ros2 param describe` shows units and meaning.
All parameters use dynamic typing so `-p rate:=2` (an integer) still configures a float parameter; the type is
checked here instead (an integer is accepted for a float, nothing else is converted).
"""

from __future__ import annotations

import inspect
import re
from collections.abc import Callable, Collection, Mapping
from dataclasses import MISSING, Field, fields, replace
from typing import Any, TypeVar

from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter

C = TypeVar("C")
FIXED = "fixed at start (restart the node to change it)"
RUNTIME = "can be changed at run time (validated; refused with a reason)"
_FIELD_COMMENT = re.compile(r"^\s+(\w+)\s*:[^#]*#\s*(.+?)\s*$")


def field_descriptions(config_type: type) -> dict[str, str]:
    """Field name -> its trailing comment in the dataclass source ("" when the source is not available)."""
    try:
        source = inspect.getsource(config_type)
    except (OSError, TypeError):
        return {}
    out: dict[str, str] = {}
    for line in source.splitlines():
        m = _FIELD_COMMENT.match(line)
        if m and m.group(1) not in out:
            out[m.group(1)] = m.group(2)
    return out


def _default(f: Field) -> Any:
    if f.default is not MISSING:
        return f.default
    if f.default_factory is not MISSING:
        return f.default_factory()
    raise ValueError(f"{f.name}: a parameter needs a default")


def to_parameter_value(value: Any) -> Any:
    """A config value as a ROS parameter value (tuples become lists)."""
    return list(value) if isinstance(value, tuple) else value


def coerce(name: str, value: Any, like: Any) -> Any:
    """`value` (as set by a user) in the type of `like` (the default): int -> float, list -> tuple; else the same
    type is required. ValueError naming the parameter otherwise."""
    if isinstance(like, bool) or isinstance(value, bool):
        if isinstance(like, bool) and isinstance(value, bool):
            return value
    elif isinstance(like, float) and isinstance(value, (int, float)):
        return float(value)
    elif isinstance(like, int) and isinstance(value, int):
        return value
    elif isinstance(like, (tuple, list)) and isinstance(value, (tuple, list)):
        return tuple(value) if isinstance(like, tuple) else list(value)
    elif isinstance(like, str) and isinstance(value, str):
        return value
    raise ValueError(f"{name}: must be of type {type(like).__name__}, got {value!r}")


class _Group:
    """Run-time parameters that change together: their defaults (for type checks), the current value (a config, or
    one parameter's value), how a change is validated (`build(current, changes)` returns the new value or raises
    ValueError) and who is told once rclpy accepted it."""

    def __init__(self, current: Any, defaults: Mapping[str, Any], build: Callable[[Any, dict], Any],
                 on_change: Callable[[Any], None] | None) -> None:
        self.current, self.defaults, self.build, self.on_change = current, dict(defaults), build, on_change
        self.pending: Any = None


class NodeParameters:
    """The run-time parameter rules of one node (one instance per node, created by `rules(node)`)."""

    def __init__(self, node: Node) -> None:
        self.groups: list[_Group] = []
        node.add_on_set_parameters_callback(self._on_set)
        node.add_post_set_parameters_callback(self._on_post_set)

    def _on_set(self, params: list[Parameter]) -> SetParametersResult:
        for group in self.groups:   # a batch refused after this callback (by rclpy or another) leaves nothing behind
            group.pending = None
        pending = []
        for group in self.groups:
            changes = {p.name: p.value for p in params if p.name in group.defaults}
            if not changes:
                continue
            try:
                values = {k: coerce(k, v, group.defaults[k]) for k, v in changes.items()}
                pending.append((group, group.build(group.current, values)))
            except (ValueError, TypeError) as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        for group, value in pending:
            group.pending = value
        return SetParametersResult(successful=True)

    def _on_post_set(self, _params: list[Parameter]) -> None:
        for group in self.groups:
            if group.pending is not None:
                group.current, group.pending = group.pending, None
                if group.on_change is not None:
                    group.on_change(group.current)


def rules(node: Node) -> NodeParameters:
    """The node's `NodeParameters` (created, and its callbacks registered, on first use)."""
    existing = getattr(node, "_uas_parameter_rules", None)
    if existing is None:
        existing = NodeParameters(node)
        node._uas_parameter_rules = existing
    return existing


def declare_config(node: Node, config_type: type[C], *, runtime: Collection[str] = (),
                   on_change: Callable[[C], None] | None = None, exclude: Collection[str] = ()) -> C:
    """Declare one parameter per field of `config_type` (a dataclass with defaults) and return the config built from
    their values (its validation errors propagate: invalid configuration fails at start, naming the field).

    Fields in `runtime` can be set later: the new config is validated and passed to `on_change` (e.g.
    `lambda c: setattr(self, "cfg", c)`); every other field is read-only. `exclude`: fields not declared here."""
    unknown = set(runtime) - {f.name for f in fields(config_type)}
    if unknown:
        raise ValueError(f"declare_config: {sorted(unknown)} are not fields of {config_type.__name__}")
    about = field_descriptions(config_type)
    values = {}
    for f in fields(config_type):
        if f.name in exclude:
            continue
        default = _default(f)
        desc = ParameterDescriptor(description=f"{about.get(f.name, '')} [{RUNTIME if f.name in runtime else FIXED}]"
                                   .lstrip(), dynamic_typing=True, read_only=f.name not in runtime)
        value = node.declare_parameter(f.name, to_parameter_value(default), desc).value
        values[f.name] = coerce(f.name, value, default) if value is not None else default
    config = config_type(**values)
    if runtime:
        rules(node).groups.append(_Group(config, {f.name: _default(f) for f in fields(config_type)
                                                  if f.name in runtime},
                                         lambda current, changes: replace(current, **changes), on_change))
    return config


def declare_fixed(node: Node, defaults: Mapping[str, Any], descriptions: Mapping[str, str] | None = None
                  ) -> dict[str, Any]:
    """Declare read-only parameters `name -> default`; returns their values (overrides applied)."""
    descriptions = descriptions or {}
    out = {}
    for name, default in defaults.items():
        desc = ParameterDescriptor(description=f"{descriptions.get(name, '')} [{FIXED}]".lstrip(),
                                   dynamic_typing=True, read_only=True)
        value = node.declare_parameter(name, to_parameter_value(default), desc).value
        out[name] = coerce(name, value, default) if value is not None and default is not None else value
    return out


def declare_runtime(node: Node, name: str, default: Any, check: Callable[[Any], Any],
                    on_change: Callable[[Any], None], description: str = "") -> Any:
    """Declare one run-time parameter: `check(value)` returns the value to use or raises ValueError (the refusal
    reason); `on_change(value)` is called once a set is accepted. Returns the (checked) start value."""
    desc = ParameterDescriptor(description=f"{description} [{RUNTIME}]".lstrip(), dynamic_typing=True)
    value = check(coerce(name, node.declare_parameter(name, to_parameter_value(default), desc).value, default))
    rules(node).groups.append(_Group(value, {name: default}, lambda _current, changes: check(changes[name]),
                                     on_change))
    return value
