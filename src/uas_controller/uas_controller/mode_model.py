"""The mode machine as a PRISM-language MDP for the Storm model checker, generated from ``modes.RULES``.

Nothing here restates a transition: for every mode and every valuation of the guards the rules of that mode
read, the export calls ``modes.first_rule`` — the function ``ModeMachine.step`` calls — and writes what it
returns as a PRISM command. A change to the table or to ``first_rule`` therefore changes the model on the next
run (docs/model-checking.md). What the export adds is the abstraction of the guards (``LATCHED``, ``FREE``,
``MEMORY``):

* *latched inputs* (tube alert, well clear, link lost, on the ground) are environment state variables, chosen
  freely at each step and read by the next one — the properties talk about them;
* *free inputs* (fault, commands, battery level, traffic feed, assignment, take-off altitude, home) are chosen
  freely at each step and not stored; only what the inputs cannot be at once is excluded (one command per step; a
  critical battery is also low, as the configuration validates; on the ground is not at take-off altitude);
* *memory* guards are the machine's own state: ``clear`` counts the control periods the threat has been clear in
  EMERGENCY_AVOID (``_clear_since``), ``climb`` the periods since TAKEOFF was entered (``since``), ``cause`` the
  cause of the last entry (and with it, through ``modes.disabled_action``, hold or land).

The environment is the MDP's nondeterminism, so "for every scheduler" means "whatever the world does". Timers
count control periods: ``ceil(seconds × control_rate)``.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from importlib import resources
from typing import Any

from uas_controller.config import ModesConfig
from uas_controller.modes import (
    AIRBORNE,
    DISABLED_ACTION_FIELD,
    RESUME,
    RULES,
    STAY,
    Cause,
    Guard,
    Mode,
    Rule,
    disabled_action,
    first_rule,
)

G = Guard
LATCHED = (G.TUBE_ALERT, G.WELL_CLEAR, G.LINK_LOST, G.ON_GROUND)  # environment state variables (properties read them)
COMMANDS = (G.COMMAND_START, G.COMMAND_RETURN, G.COMMAND_LAND, G.COMMAND_DISABLE, G.COMMAND_RESET)
FREE = (G.FAULT, *COMMANDS, G.BATTERY_CRITICAL, G.BATTERY_LOW, G.TRAFFIC_LOST, G.ASSIGNMENT, G.TAKEOFF_ALTITUDE,
        G.AT_HOME)
MEMORY = (G.HOLD_ELAPSED, G.TAKEOFF_TIMED_OUT, G.DISABLED_BY_TRAFFIC, G.HOLDING_FOR_FEED)
# where the model tracks a memory guard's timer (the runtime's value elsewhere is stale and the model's is not kept)
TRACKED_IN = {G.HOLD_ELAPSED: {Mode.EMERGENCY_AVOID}, G.TAKEOFF_TIMED_OUT: {Mode.TAKEOFF}}


def periods(seconds: float, control_rate: float) -> int:
    """Control periods until a timer of ``seconds`` has expired (``t − t0 >= seconds`` at the step rate)."""
    return max(0, math.ceil(seconds * control_rate - 1e-9))


@dataclass(frozen=True)
class ModelParameters:
    """What the model takes from the configuration."""

    hold: int            # alert_hold_time in control periods
    takeoff: int         # takeoff_timeout in control periods
    hold_causes: tuple[Cause, ...]   # causes of DISABLED whose configured action is hold
    ground_excludes_takeoff: bool    # landed_altitude < takeoff_altitude − takeoff_tolerance

    @classmethod
    def from_config(cls, modes: ModesConfig, control_rate: float) -> ModelParameters:
        return cls(periods(modes.alert_hold_time, control_rate), periods(modes.takeoff_timeout, control_rate),
                   tuple(c for c in DISABLED_ACTION_FIELD if disabled_action(modes, c) == "hold"),
                   modes.landed_altitude < modes.takeoff_altitude - modes.takeoff_tolerance)


def _free_valuations(free: list[Guard], p: ModelParameters) -> Iterator[dict[Guard, bool]]:
    """Every physically possible valuation of the free inputs a mode reads."""
    others = [g for g in free if g not in COMMANDS and g not in (G.BATTERY_LOW, G.BATTERY_CRITICAL)]
    commands = [None, *(g for g in COMMANDS if g in free)]
    battery = [(False, False), (True, False), (True, True)]   # (low, critical): ok, low, critical
    for cmd, (low, critical), bits in itertools.product(commands, battery, itertools.product((False, True),
                                                                                           repeat=len(others))):
        v = dict(zip(others, bits, strict=True))
        v.update({g: g is cmd for g in COMMANDS})
        v[G.BATTERY_LOW], v[G.BATTERY_CRITICAL] = low, critical
        yield v


@dataclass(frozen=True)
class Outcome:
    """What one step does: a rule fires (or none: ``rule`` None, the machine stays)."""

    rule: Rule | None

    def update(self, mode: Mode) -> str:
        r = self.rule
        threat = "(tube_alert | well_clear)"
        if r is None or r.target is STAY:
            parts = []
            if mode is Mode.EMERGENCY_AVOID:
                parts.append(f"(clear'={threat} ? 0 : min(clear+1, HOLD))")
            if mode is Mode.TAKEOFF:
                parts.append("(climb'=min(climb+1, TAKEOFF_LIMIT))")
            return " & ".join(parts) or "true"
        target = "resume" if r.target == RESUME else r.target.name
        parts = [f"(mode'={target})", f"(cause'=C_{r.cause.name})"]
        if r.target == RESUME:
            parts += ["(resume'=PATROL)", "(clear'=0)", "(climb'=(resume=TAKEOFF ? 1 : 0))"]
        else:
            if r.target is Mode.EMERGENCY_AVOID:
                parts += [f"(resume'={mode.name})", "(clear'=0)"]
            elif mode is Mode.EMERGENCY_AVOID:
                parts += ["(resume'=PATROL)", "(clear'=0)"]
            parts.append(f"(climb'={1 if r.target is Mode.TAKEOFF else 0})")
        return " & ".join(parts)

    def label(self, rules: tuple[Rule, ...]) -> str:
        if self.rule is None:
            return "no rule matches: stay"
        r = self.rule
        target = "STAY" if r.target is STAY else "RESUME" if r.target == RESUME else r.target.name
        return f"rule {rules.index(r)}: -> {target} ({r.cause.name})"


def _memory_expr(g: Guard, p: ModelParameters) -> str:
    """The PRISM expression of a memory guard over the agent module's variables."""
    if g is G.HOLD_ELAPSED:
        return "clear>=HOLD"
    if g is G.TAKEOFF_TIMED_OUT:
        return "climb>=TAKEOFF_LIMIT"
    if g is G.DISABLED_BY_TRAFFIC:
        return "cause=C_TRAFFIC_LOST"
    held = [c for c in (Cause.LINK_LOST, Cause.TRAFFIC_LOST) if c in p.hold_causes]
    return "(mode=DISABLED & (" + " | ".join(f"cause=C_{c.name}" for c in held) + "))" if held else "false"


def _lit(expr: str, value: bool) -> str:
    return expr if value else f"!({expr})"


def export(modes: ModesConfig, control_rate: float, rules: tuple[Rule, ...] = RULES) -> str:
    """The PRISM MDP of the mode machine with ``rules`` (default: the shipped table) under ``modes``."""
    p = ModelParameters.from_config(modes, control_rate)
    lines = ["// Generated by uas_controller.mode_model from uas_controller.modes.RULES: do not edit.", "mdp", ""]
    lines += [f"const int {m.name} = {m.value};" for m in Mode]
    lines += [f"const int C_{c.name} = {c.value};" for c in Cause]
    lines += [f"const int HOLD = {p.hold};           // alert_hold_time = {modes.alert_hold_time} s",
              f"const int TAKEOFF_LIMIT = {p.takeoff};  // takeoff_timeout = {modes.takeoff_timeout} s",
              f"// one step = one control period = {1.0 / control_rate:g} s", ""]
    lines += ["module environment", "  // latched inputs: chosen at each step, read by the next one"]
    lines += [f"  {g.value} : bool init {str(g is G.ON_GROUND).lower()};" for g in LATCHED]   # IDLE on the ground
    for bits in itertools.product((False, True), repeat=len(LATCHED)):
        lines.append("  [step] true -> " + " & ".join(f"({g.value}'={str(b).lower()})"
                                                      for g, b in zip(LATCHED, bits, strict=True)) + ";")
    lines += ["endmodule", "", "module agent",
              f"  mode : [0..{max(m.value for m in Mode)}] init IDLE;",
              f"  cause : [0..{max(c.value for c in Cause)}] init C_NONE;",
              f"  resume : [0..{max(m.value for m in Mode)}] init PATROL;   // kept only in EMERGENCY_AVOID",
              "  clear : [0..HOLD] init 0;            // periods the threat has been clear in EMERGENCY_AVOID",
              "  climb : [0..TAKEOFF_LIMIT] init 0;   // periods since TAKEOFF was entered"]
    for mode in Mode:
        lines += [f"  // ---- {mode.name}"] + [f"  {c}" for c in _commands(mode, rules, p)]
    lines += ["endmodule", ""]
    lines.append('label "flying" = ' + " | ".join(f"mode={m.name}" for m in sorted(AIRBORNE, key=lambda m: m.value))
                 + ";")
    holding = " | ".join(f"cause=C_{c.name}" for c in p.hold_causes) or "false"
    lines.append(f'label "holding" = mode=DISABLED & ({holding});')
    return "\n".join(lines) + "\n"


def _commands(mode: Mode, rules: tuple[Rule, ...], p: ModelParameters) -> list[str]:
    applicable = [r for r in rules if mode in r.sources]
    for r in applicable:
        if r.target is Mode.DISABLED and r.cause not in DISABLED_ACTION_FIELD:
            raise ValueError(f"a rule from {mode.name} disables for {r.cause.name}, which has no hold/land action")
    read = {g for r in applicable for g in r.when | r.unless}
    for g in read & set(TRACKED_IN):
        if mode not in TRACKED_IN[g]:
            raise ValueError(f"a rule from {mode.name} reads {g.name}, whose timer the model keeps only in "
                             f"{sorted(m.name for m in TRACKED_IN[g])}")
    if G.HOLD_ELAPSED in read:   # the runtime restarts the hold timer on any threat: the guard reads both
        read |= {G.TUBE_ALERT, G.WELL_CLEAR}
    latched = [g for g in LATCHED if g in read]
    memory = [g for g in MEMORY if g in read]
    free = [g for g in FREE if g in read]
    frees = list(_free_valuations(free, p))
    out = []
    for bits in itertools.product((False, True), repeat=len(latched) + len(memory)):
        state = dict(zip(latched + memory, bits, strict=True))
        outcomes: dict[int, Outcome] = {}
        for v in frees:
            guards = {g: False for g in Guard} | v | state
            if p.ground_excludes_takeoff and guards[G.ON_GROUND] and guards[G.TAKEOFF_ALTITUDE]:
                continue   # not possible at once
            if G.HOLD_ELAPSED in state:
                guards[G.HOLD_ELAPSED] = state[G.HOLD_ELAPSED] and not (state[G.TUBE_ALERT] or state[G.WELL_CLEAR])
            rule = first_rule(rules, mode, guards)
            outcomes.setdefault(-1 if rule is None else rules.index(rule), Outcome(rule))
        cond = " & ".join([f"mode={mode.name}"] + [_lit(g.value, state[g]) for g in latched]
                          + [_lit(_memory_expr(g, p), state[g]) for g in memory])
        for _, o in sorted(outcomes.items()):
            out.append(f"[step] {cond} -> {o.update(mode)};   // {o.label(rules)}")
    return out


def spec_text() -> str:
    """The packaged property file of the mode machine."""
    return resources.files("uas_controller").joinpath("specs/mode_machine.props").read_text()


def describe(state: Mapping[str, Any]) -> str:
    """One model state in mode names, for counterexample traces."""
    mode, cause = Mode(state["mode"]), Cause(state["cause"])
    inputs = ["on the ground" if state[G.ON_GROUND.value] else "in the air"]
    inputs += [g.value for g in LATCHED if g is not G.ON_GROUND and state[g.value]]
    timers = f"clear={state['clear']}" if mode is Mode.EMERGENCY_AVOID else \
        f"climb={state['climb']}" if mode is Mode.TAKEOFF else ""
    resume = f" resume={Mode(state['resume']).name}" if mode is Mode.EMERGENCY_AVOID else ""
    return f"{mode.name:<15} cause={cause.name:<16} {timers:<10}{resume} | {', '.join(inputs)}".rstrip()
