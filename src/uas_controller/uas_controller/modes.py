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
"""

from __future__ import annotations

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


@dataclass
class ModeMachine:
    """The TFSM; ``mode``, ``since`` (entry time) and ``cause`` (of the last entry) are published in the state."""

    config: ModesConfig
    mode: Mode = Mode.IDLE
    since: float = 0.0
    cause: Cause = Cause.NONE
    resume_mode: Mode = Mode.PATROL     # where EMERGENCY_AVOID returns to
    disabled_action: str = "hold"       # hold | land, chosen by the cause that disabled the agent
    history: list[Transition] = field(default_factory=list)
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
        target, cause = self._guard(inp)
        if target is None:
            return None
        return self._enter(inp.t, target, cause)

    def _enter(self, t: float, target: Mode, cause: Cause) -> Transition:
        tr = Transition(t, self.mode, target, cause)
        if target is Mode.EMERGENCY_AVOID:
            self.resume_mode = self.mode
            self._clear_since = None
        if target is Mode.DISABLED:
            c = self.config
            self.disabled_action = {Cause.FAULT: c.disabled_action_fault, Cause.TAKEOFF_TIMEOUT:
                                    c.disabled_action_fault, Cause.BATTERY_CRITICAL: c.disabled_action_battery,
                                    Cause.LINK_LOST: c.disabled_action_link,
                                    Cause.TRAFFIC_LOST: c.disabled_action_traffic,
                                    Cause.COMMAND_DISABLE: c.disabled_action_command}[cause]
        self.mode, self.since, self.cause = target, t, cause
        self.history.append(tr)
        return tr

    def _guard(self, inp: ModeInputs) -> tuple[Mode | None, Cause]:
        c, mode = self.config, self.mode
        if not inp.healthy and mode is not Mode.DISABLED:
            return Mode.DISABLED, Cause.FAULT
        threat = Cause.TUBE_ALERT if inp.tube_alert else Cause.WELL_CLEAR if inp.aircraft_well_clear else None
        if mode in AIRBORNE and threat is not None:
            return Mode.EMERGENCY_AVOID, threat
        if mode is Mode.EMERGENCY_AVOID:
            if threat is not None:
                self._clear_since = None
                return None, Cause.NONE
            if self._clear_since is None:
                self._clear_since = inp.t
            if inp.t - self._clear_since >= c.alert_hold_time:
                return self.resume_mode, Cause.THREAT_CLEARED
            return None, Cause.NONE
        if mode is not Mode.DISABLED:
            if inp.command is Command.DISABLE:
                return Mode.DISABLED, Cause.COMMAND_DISABLE
            if mode is not Mode.IDLE:
                if inp.battery < c.battery_critical:
                    return Mode.DISABLED, Cause.BATTERY_CRITICAL
                if not inp.link_ok:
                    return Mode.DISABLED, Cause.LINK_LOST
                if not inp.traffic_ok:
                    return Mode.DISABLED, Cause.TRAFFIC_LOST
        return self._mode_guard(inp)

    def _mode_guard(self, inp: ModeInputs) -> tuple[Mode | None, Cause]:
        c, mode, cmd = self.config, self.mode, inp.command
        if mode is Mode.IDLE:
            if cmd is Command.START:
                return Mode.TAKEOFF, Cause.COMMAND_START
            if c.auto_takeoff and inp.has_assignment and inp.battery >= c.battery_return:
                return Mode.TAKEOFF, Cause.ASSIGNMENT
        elif mode is Mode.DISABLED:
            if self.cause is Cause.TRAFFIC_LOST and not inp.link_ok:
                return Mode.DISABLED, Cause.LINK_LOST
            if (self.cause in (Cause.LINK_LOST, Cause.TRAFFIC_LOST) and self.disabled_action == "hold"
                    and inp.link_ok and inp.traffic_ok and inp.height > c.landed_altitude):
                return Mode.PATROL, Cause.RECOVERED
            if cmd is Command.RESET and inp.height <= c.landed_altitude and inp.healthy:
                return Mode.IDLE, Cause.COMMAND_RESET
        elif cmd is Command.LAND and mode is not Mode.LAND:
            return Mode.LAND, Cause.COMMAND_LAND
        elif cmd is Command.RETURN and mode in (Mode.TAKEOFF, Mode.PATROL):
            return Mode.RETURN, Cause.COMMAND_RETURN
        elif mode is Mode.TAKEOFF:
            if inp.height >= c.takeoff_altitude - c.takeoff_tolerance:
                return Mode.PATROL, Cause.TAKEOFF_COMPLETE
            if inp.t - self.since >= c.takeoff_timeout:
                return Mode.DISABLED, Cause.TAKEOFF_TIMEOUT
        elif mode is Mode.PATROL and inp.battery < c.battery_return:
            return Mode.RETURN, Cause.BATTERY_LOW
        elif mode is Mode.RETURN and inp.at_home:
            return Mode.LAND, Cause.HOME_REACHED
        elif mode is Mode.LAND and inp.height <= c.landed_altitude:
            return Mode.IDLE, Cause.LANDED
        return None, Cause.NONE
