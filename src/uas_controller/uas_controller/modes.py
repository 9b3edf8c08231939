"""Timed finite-state mode machine of one agent (the seed paper's behavioural states; the TFSM of its future work).

States: IDLE, TAKEOFF, PATROL, EMERGENCY_AVOID, RETURN, LAND, DISABLED. ``step`` evaluates the guards in a fixed
priority order and takes at most one transition per call; every transition carries a ``Cause`` and is returned
(the agent logs and publishes it). Priorities, highest first (docs/controller.md, "Mode machine"):

1. FAULT (vehicle unhealthy) → DISABLED from anywhere but DISABLED — nothing else can be flown without a vehicle.
2. Threat (tube alert, or a piloted aircraft inside the well-clear volume) → EMERGENCY_AVOID from any airborne mode;
   piloted aircraft always have priority, so while avoiding, battery, link and commands are deferred.
3. EMERGENCY_AVOID → the mode it interrupted, once the threat has been clear for ``alert_hold_time`` (timed).
4. BATTERY_CRITICAL, LINK_LOST, TRAFFIC_LOST, COMMAND_DISABLE → DISABLED (action hold or land per cause, from the
   config).
5. Commands: LAND → LAND, RETURN → RETURN, START → TAKEOFF (from IDLE), RESET → IDLE (DISABLED and landed).
   DISABLED by LINK_LOST or TRAFFIC_LOST with action hold → PATROL (RECOVERED) once link and traffic feed are both
   back: the vehicle held in the air, nothing is wrong with it, so it rejoins (the planner re-assigns it).
   DISABLED by TRAFFIC_LOST → DISABLED by LINK_LOST when the whole link goes too (the lost link explains the lost
   feed; its configured action applies).
6. Mode-specific guards: assignment → TAKEOFF, takeoff complete / timeout (timed), battery low → RETURN,
   home reached → LAND, landed → IDLE.

The machine is data: ``RULES`` lists the transitions in that priority order, each a set of source modes, the
``Guard`` predicates that must hold and must not, a target and a cause. ``step`` evaluates the predicates once
(``ModeMachine.observe``) and takes the first rule that matches (``first_rule``); ``mode_model.py`` exports the
same table and the same ``first_rule`` into the model checker's language (docs/model-checking.md), so the model
cannot drift from the code.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import Enum

from uas_controller.config import ModesConfig


class Mode(Enum):
    IDLE = 0
    TAKEOFF = 1
    PATROL = 2
    EMERGENCY_AVOID = 3
    RETURN = 4
    LAND = 5
    DISABLED = 6


class Cause(Enum):
    NONE = 0
    ASSIGNMENT = 1          # IDLE → TAKEOFF: a non-empty assignment arrived (auto_takeoff)
    COMMAND_START = 2       # IDLE → TAKEOFF
    TAKEOFF_COMPLETE = 3    # TAKEOFF → PATROL
    TAKEOFF_TIMEOUT = 4     # TAKEOFF → DISABLED
    TUBE_ALERT = 5          # → EMERGENCY_AVOID: reach node reports a tube collision
    WELL_CLEAR = 6          # → EMERGENCY_AVOID: aircraft inside well clear, or a predicted conflict (conflict.py)
    THREAT_CLEARED = 7      # EMERGENCY_AVOID → previous mode after alert_hold_time
    BATTERY_LOW = 8         # PATROL → RETURN
    BATTERY_CRITICAL = 9    # → DISABLED
    LINK_LOST = 10          # → DISABLED
    FAULT = 11              # → DISABLED: vehicle backend unhealthy
    COMMAND_RETURN = 12     # → RETURN
    COMMAND_LAND = 13       # → LAND
    COMMAND_DISABLE = 14    # → DISABLED
    COMMAND_RESET = 15      # DISABLED → IDLE (landed)
    HOME_REACHED = 16       # RETURN → LAND
    LANDED = 17             # LAND → IDLE
    TRAFFIC_LOST = 18       # → DISABLED: no traffic picture for traffic_timeout (never fly as if the sky were empty)
    RECOVERED = 19          # DISABLED (hold; link or traffic lost) → PATROL: link and traffic feed are back


class Command(Enum):
    """Operator commands (ModeCommand message)."""

    NONE = 0
    START = 1
    RETURN = 2
    LAND = 3
    DISABLE = 4
    RESET = 5


AIRBORNE = frozenset({Mode.TAKEOFF, Mode.PATROL, Mode.RETURN, Mode.LAND})


@dataclass(frozen=True)
class ModeInputs:
    """What the guards look at, sampled once per control step."""

    t: float                       # [s] time
    height: float                  # [m] height above the start point
    has_assignment: bool = False
    tube_alert: bool = False
    aircraft_well_clear: bool = False  # an aircraft inside the well-clear volume, or predicted into the conflict
    #                                    cylinder within modes.conflict_lookahead (conflict.py)
    healthy: bool = True
    battery: float = 1.0           # [1] remaining fraction
    link_ok: bool = True
    traffic_ok: bool = True        # a traffic picture arrived within traffic_timeout (or none ever did)
    at_home: bool = False          # horizontally within home_tolerance of home
    command: Command = Command.NONE


@dataclass(frozen=True)
class Transition:
    t: float
    source: Mode
    target: Mode
    cause: Cause


class Guard(Enum):
    """The predicates the rules test, each evaluated once per step from ``ModeInputs`` and the machine's memory."""

    FAULT = "fault"                        # vehicle backend unhealthy
    TUBE_ALERT = "tube_alert"              # an alert that demands EMERGENCY_AVOID (Agent.emergency_alerts)
    WELL_CLEAR = "well_clear"              # an aircraft inside well clear or predicted into the conflict cylinder
    HOLD_ELAPSED = "hold_elapsed"          # EMERGENCY_AVOID: the threat has been clear for alert_hold_time
    COMMAND_START = "command_start"
    COMMAND_RETURN = "command_return"
    COMMAND_LAND = "command_land"
    COMMAND_DISABLE = "command_disable"
    COMMAND_RESET = "command_reset"
    BATTERY_CRITICAL = "battery_critical"  # battery < battery_critical
    BATTERY_LOW = "battery_low"            # battery < battery_return (implied by BATTERY_CRITICAL, validated)
    LINK_LOST = "link_lost"
    TRAFFIC_LOST = "traffic_lost"
    ASSIGNMENT = "assignment"              # auto_takeoff and a new non-empty assignment
    TAKEOFF_ALTITUDE = "takeoff_altitude"  # height within takeoff_tolerance of takeoff_altitude (or above)
    TAKEOFF_TIMED_OUT = "takeoff_timed_out"  # takeoff_timeout since TAKEOFF was entered
    AT_HOME = "at_home"
    ON_GROUND = "on_ground"                # height <= landed_altitude
    DISABLED_BY_TRAFFIC = "disabled_by_traffic"  # the last entry's cause is TRAFFIC_LOST
    HOLDING_FOR_FEED = "holding_for_feed"  # DISABLED by LINK_LOST or TRAFFIC_LOST with action hold


# [s] a timer has expired once t − t0 >= bound − TIME_TOLERANCE: the node's time is nanoseconds × 1e-9, whose
# differences miss the bound by ~1e-15 s (8.1 − 5.1000000000000005 < 3.0) and then expired a period late; 1 µs
# is far above that rounding and far below a control period.
TIME_TOLERANCE = 1e-6

RESUME = "resume"   # rule target: the mode EMERGENCY_AVOID interrupted (ModeMachine.resume_mode)
STAY = None         # rule target: no transition this step, and no lower rule is looked at


@dataclass(frozen=True)
class Rule:
    """One row of the transition table: from ``sources``, when every guard of ``when`` holds and none of
    ``unless``, go to ``target`` (a Mode, RESUME or STAY) with ``cause``."""

    sources: frozenset[Mode]
    target: Mode | str | None
    cause: Cause
    when: frozenset[Guard] = frozenset()
    unless: frozenset[Guard] = frozenset()

    def matches(self, mode: Mode, guards: Mapping[Guard, bool]) -> bool:
        return (mode in self.sources and all(guards[g] for g in self.when)
                and not any(guards[g] for g in self.unless))


def _rule(sources: frozenset[Mode] | set[Mode], target: Mode | str | None, cause: Cause = Cause.NONE,
          when: tuple[Guard, ...] = (), unless: tuple[Guard, ...] = ()) -> Rule:
    return Rule(frozenset(sources), target, cause, frozenset(when), frozenset(unless))


G = Guard
ALL = frozenset(Mode)
EA = Mode.EMERGENCY_AVOID

# The transition table, highest priority first (the module docstring's numbering).
RULES: tuple[Rule, ...] = (
    _rule(ALL - {Mode.DISABLED}, Mode.DISABLED, Cause.FAULT, when=(G.FAULT,)),                          # 1
    _rule(AIRBORNE, EA, Cause.TUBE_ALERT, when=(G.TUBE_ALERT,)),                                        # 2
    _rule(AIRBORNE, EA, Cause.WELL_CLEAR, when=(G.WELL_CLEAR,)),
    _rule({EA}, STAY, when=(G.TUBE_ALERT,)),                                                            # 3
    _rule({EA}, STAY, when=(G.WELL_CLEAR,)),
    _rule({EA}, RESUME, Cause.THREAT_CLEARED, when=(G.HOLD_ELAPSED,)),
    _rule({EA}, STAY),                                      # everything else is deferred while avoiding
    _rule(ALL - {Mode.DISABLED, EA}, Mode.DISABLED, Cause.COMMAND_DISABLE, when=(G.COMMAND_DISABLE,)),  # 4
    _rule(AIRBORNE, Mode.DISABLED, Cause.BATTERY_CRITICAL, when=(G.BATTERY_CRITICAL,)),
    _rule(AIRBORNE, Mode.DISABLED, Cause.LINK_LOST, when=(G.LINK_LOST,)),
    _rule(AIRBORNE, Mode.DISABLED, Cause.TRAFFIC_LOST, when=(G.TRAFFIC_LOST,)),
    _rule({Mode.IDLE}, Mode.TAKEOFF, Cause.COMMAND_START, when=(G.COMMAND_START,)),                     # 5, 6
    _rule({Mode.IDLE}, Mode.TAKEOFF, Cause.ASSIGNMENT, when=(G.ASSIGNMENT,), unless=(G.BATTERY_LOW,)),
    _rule({Mode.DISABLED}, Mode.DISABLED, Cause.LINK_LOST, when=(G.DISABLED_BY_TRAFFIC, G.LINK_LOST)),
    _rule({Mode.DISABLED}, Mode.PATROL, Cause.RECOVERED, when=(G.HOLDING_FOR_FEED,),
          unless=(G.LINK_LOST, G.TRAFFIC_LOST, G.ON_GROUND)),
    _rule({Mode.DISABLED}, Mode.IDLE, Cause.COMMAND_RESET, when=(G.COMMAND_RESET, G.ON_GROUND), unless=(G.FAULT,)),
    _rule({Mode.TAKEOFF, Mode.PATROL, Mode.RETURN}, Mode.LAND, Cause.COMMAND_LAND, when=(G.COMMAND_LAND,)),
    _rule({Mode.TAKEOFF, Mode.PATROL}, Mode.RETURN, Cause.COMMAND_RETURN, when=(G.COMMAND_RETURN,)),
    _rule({Mode.TAKEOFF}, Mode.PATROL, Cause.TAKEOFF_COMPLETE, when=(G.TAKEOFF_ALTITUDE,)),
    _rule({Mode.TAKEOFF}, Mode.DISABLED, Cause.TAKEOFF_TIMEOUT, when=(G.TAKEOFF_TIMED_OUT,)),
    _rule({Mode.PATROL}, Mode.RETURN, Cause.BATTERY_LOW, when=(G.BATTERY_LOW,)),
    _rule({Mode.RETURN}, Mode.LAND, Cause.HOME_REACHED, when=(G.AT_HOME,)),
    _rule({Mode.LAND}, Mode.IDLE, Cause.LANDED, when=(G.ON_GROUND,)),
)

COMMAND_GUARDS = {Command.START: G.COMMAND_START, Command.RETURN: G.COMMAND_RETURN, Command.LAND: G.COMMAND_LAND,
                  Command.DISABLE: G.COMMAND_DISABLE, Command.RESET: G.COMMAND_RESET}

# Which configuration field chooses hold or land for each cause of DISABLED.
DISABLED_ACTION_FIELD = {Cause.FAULT: "disabled_action_fault", Cause.TAKEOFF_TIMEOUT: "disabled_action_fault",
                         Cause.BATTERY_CRITICAL: "disabled_action_battery", Cause.LINK_LOST: "disabled_action_link",
                         Cause.TRAFFIC_LOST: "disabled_action_traffic",
                         Cause.COMMAND_DISABLE: "disabled_action_command"}


def first_rule(rules: tuple[Rule, ...], mode: Mode, guards: Mapping[Guard, bool]) -> Rule | None:
    """The rule that fires: the first that matches (None: no rule matches, no transition)."""
    return next((r for r in rules if r.matches(mode, guards)), None)


def disabled_action(config: ModesConfig, cause: Cause) -> str:
    """hold | land: what DISABLED does when entered for ``cause``."""
    return getattr(config, DISABLED_ACTION_FIELD[cause])


@dataclass
class ModeMachine:
    """The TFSM; ``mode``, ``since`` (entry time) and ``cause`` (of the last entry) are published in the state.
    ``rules`` is the transition table (``RULES``; a test may pass a mutated one)."""

    config: ModesConfig
    mode: Mode = Mode.IDLE
    since: float = 0.0
    cause: Cause = Cause.NONE
    resume_mode: Mode = Mode.PATROL     # where EMERGENCY_AVOID returns to
    disabled_action: str = "hold"       # hold | land, chosen by the cause that disabled the agent
    history: list[Transition] = field(default_factory=list)
    rules: tuple[Rule, ...] = RULES
    _clear_since: float | None = None

    def accepts(self, command: Command) -> tuple[bool, str]:
        """Whether ``command`` can act from the current mode (for the set_mode service); reason when not."""
        allowed = {Command.START: {Mode.IDLE}, Command.RETURN: {Mode.TAKEOFF, Mode.PATROL},
                   Command.LAND: {Mode.TAKEOFF, Mode.PATROL, Mode.RETURN},
                   Command.DISABLE: set(Mode) - {Mode.DISABLED, Mode.EMERGENCY_AVOID},
                   Command.RESET: {Mode.DISABLED}}.get(command, set())
        if self.mode in allowed:
            return True, ""
        if self.mode is Mode.EMERGENCY_AVOID:
            return False, "deferred: emergency avoidance has priority"
        return False, f"{command.name.lower()} not allowed in {self.mode.name}"

    def step(self, inp: ModeInputs) -> Transition | None:
        """Evaluate the guards; take at most one transition. Returns it, or None."""
        if self.mode is Mode.EMERGENCY_AVOID:   # the hold timer restarts on any threat
            if inp.tube_alert or inp.aircraft_well_clear:
                self._clear_since = None
            elif self._clear_since is None:
                self._clear_since = inp.t
        rule = first_rule(self.rules, self.mode, self.observe(inp))
        if rule is None or rule.target is STAY:
            return None
        target = self.resume_mode if rule.target == RESUME else rule.target
        return self._enter(inp.t, target, rule.cause)

    def observe(self, inp: ModeInputs) -> dict[Guard, bool]:
        """Every guard's value at this step."""
        c = self.config
        held = self.mode is Mode.DISABLED and self.disabled_action == "hold"
        return {G.FAULT: not inp.healthy, G.TUBE_ALERT: inp.tube_alert, G.WELL_CLEAR: inp.aircraft_well_clear,
                G.HOLD_ELAPSED: self._clear_since is not None
                and inp.t - self._clear_since >= c.alert_hold_time - TIME_TOLERANCE,
                **{g: inp.command is cmd for cmd, g in COMMAND_GUARDS.items()},
                G.BATTERY_CRITICAL: inp.battery < c.battery_critical, G.BATTERY_LOW: inp.battery < c.battery_return,
                G.LINK_LOST: not inp.link_ok, G.TRAFFIC_LOST: not inp.traffic_ok,
                G.ASSIGNMENT: c.auto_takeoff and inp.has_assignment,
                G.TAKEOFF_ALTITUDE: inp.height >= c.takeoff_altitude - c.takeoff_tolerance,
                G.TAKEOFF_TIMED_OUT: inp.t - self.since >= c.takeoff_timeout - TIME_TOLERANCE,
                G.AT_HOME: inp.at_home,
                G.ON_GROUND: inp.height <= c.landed_altitude, G.DISABLED_BY_TRAFFIC: self.cause is Cause.TRAFFIC_LOST,
                G.HOLDING_FOR_FEED: held and self.cause in (Cause.LINK_LOST, Cause.TRAFFIC_LOST)}

    def _enter(self, t: float, target: Mode, cause: Cause) -> Transition:
        tr = Transition(t, self.mode, target, cause)
        if target is Mode.EMERGENCY_AVOID:
            self.resume_mode = self.mode
            self._clear_since = None
        if target is Mode.DISABLED:
            self.disabled_action = disabled_action(self.config, cause)
        self.mode, self.since, self.cause = target, t, cause
        self.history.append(tr)
        return tr
