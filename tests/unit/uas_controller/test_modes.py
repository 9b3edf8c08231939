"""Timed mode machine: every transition with its cause, priorities, timers and the hold/land choice."""

import dataclasses

import pytest

from uas_controller.config import ModesConfig
from uas_controller.modes import Cause, Command, Mode, ModeInputs, ModeMachine

CFG = ModesConfig(takeoff_altitude=30.0, takeoff_tolerance=1.0, takeoff_timeout=20.0, alert_hold_time=3.0,
                  battery_return=0.25, battery_critical=0.1)
AIR = ModeInputs(t=0.0, height=30.0, has_assignment=True)


def machine(mode: Mode, t: float = 0.0) -> ModeMachine:
    m = ModeMachine(CFG)
    m.mode, m.since = mode, t
    return m


def inputs(**kw) -> ModeInputs:
    return dataclasses.replace(AIR, **kw)


# (start mode, inputs, expected target, expected cause): one row per transition of the machine.
TRANSITIONS = [
    (Mode.IDLE, inputs(height=0.0), Mode.TAKEOFF, Cause.ASSIGNMENT),
    (Mode.IDLE, inputs(height=0.0, has_assignment=False, command=Command.START), Mode.TAKEOFF, Cause.COMMAND_START),
    (Mode.TAKEOFF, inputs(height=29.5), Mode.PATROL, Cause.TAKEOFF_COMPLETE),
    (Mode.TAKEOFF, inputs(height=5.0, t=20.0), Mode.DISABLED, Cause.TAKEOFF_TIMEOUT),
    (Mode.TAKEOFF, inputs(height=5.0, tube_alert=True), Mode.EMERGENCY_AVOID, Cause.TUBE_ALERT),
    (Mode.PATROL, inputs(tube_alert=True), Mode.EMERGENCY_AVOID, Cause.TUBE_ALERT),
    (Mode.PATROL, inputs(aircraft_well_clear=True), Mode.EMERGENCY_AVOID, Cause.WELL_CLEAR),
    (Mode.RETURN, inputs(aircraft_well_clear=True), Mode.EMERGENCY_AVOID, Cause.WELL_CLEAR),
    (Mode.LAND, inputs(height=10.0, tube_alert=True), Mode.EMERGENCY_AVOID, Cause.TUBE_ALERT),
    (Mode.PATROL, inputs(battery=0.2), Mode.RETURN, Cause.BATTERY_LOW),
    (Mode.PATROL, inputs(command=Command.RETURN), Mode.RETURN, Cause.COMMAND_RETURN),
    (Mode.TAKEOFF, inputs(height=5.0, command=Command.RETURN), Mode.RETURN, Cause.COMMAND_RETURN),
    (Mode.PATROL, inputs(command=Command.LAND), Mode.LAND, Cause.COMMAND_LAND),
    (Mode.RETURN, inputs(command=Command.LAND), Mode.LAND, Cause.COMMAND_LAND),
    (Mode.RETURN, inputs(at_home=True), Mode.LAND, Cause.HOME_REACHED),
    (Mode.LAND, inputs(height=0.2), Mode.IDLE, Cause.LANDED),
    (Mode.PATROL, inputs(battery=0.05), Mode.DISABLED, Cause.BATTERY_CRITICAL),
    (Mode.RETURN, inputs(link_ok=False), Mode.DISABLED, Cause.LINK_LOST),
    (Mode.PATROL, inputs(traffic_ok=False), Mode.DISABLED, Cause.TRAFFIC_LOST),
    (Mode.PATROL, inputs(healthy=False), Mode.DISABLED, Cause.FAULT),
    (Mode.IDLE, inputs(height=0.0, healthy=False), Mode.DISABLED, Cause.FAULT),
    (Mode.EMERGENCY_AVOID, inputs(healthy=False, tube_alert=True), Mode.DISABLED, Cause.FAULT),
    (Mode.PATROL, inputs(command=Command.DISABLE), Mode.DISABLED, Cause.COMMAND_DISABLE),
    (Mode.IDLE, inputs(height=0.0, command=Command.DISABLE), Mode.DISABLED, Cause.COMMAND_DISABLE),
    (Mode.DISABLED, inputs(height=0.1, command=Command.RESET), Mode.IDLE, Cause.COMMAND_RESET),
]


@pytest.mark.parametrize(("start", "inp", "target", "cause"), TRANSITIONS,
                         ids=[f"{s.name}-{c.name}" for s, _, _, c in TRANSITIONS])
def test_transition(start, inp, target, cause):
    m = machine(start)
    tr = m.step(inp)
    assert tr is not None and (tr.source, tr.target, tr.cause) == (start, target, cause)
    assert (m.mode, m.cause, m.since) == (target, cause, inp.t) and m.history[-1] == tr


def test_every_cause_is_covered_by_the_table():
    covered = {c for *_, c in TRANSITIONS} | {Cause.THREAT_CLEARED, Cause.RECOVERED, Cause.NONE}  # own tests
    assert covered == set(Cause)


@pytest.mark.parametrize(("start", "inp"), [
    (Mode.IDLE, inputs(height=0.0, has_assignment=False)),
    (Mode.IDLE, inputs(height=0.0, battery=0.2)),           # not enough battery to start
    (Mode.IDLE, inputs(height=0.0, tube_alert=True, has_assignment=False)),  # on the ground: no emergency
    (Mode.TAKEOFF, inputs(height=20.0, t=5.0)),
    (Mode.PATROL, inputs()),
    (Mode.DISABLED, inputs(height=10.0, command=Command.RESET)),  # reset only on the ground
    (Mode.DISABLED, inputs(height=0.0, command=Command.START)),
    (Mode.EMERGENCY_AVOID, inputs(battery=0.05, link_ok=False, command=Command.LAND, tube_alert=True)),
])
def test_no_transition(start, inp):
    m = machine(start)
    assert m.step(inp) is None and m.mode is start


def test_emergency_is_left_only_after_the_threat_is_clear_for_the_hold_time():
    m = machine(Mode.RETURN)
    assert m.step(inputs(t=1.0, aircraft_well_clear=True)).target is Mode.EMERGENCY_AVOID
    assert m.step(inputs(t=2.0)) is None                       # clear from t=2
    assert m.step(inputs(t=4.0, tube_alert=True)) is None      # threat again: hold timer restarts
    assert m.step(inputs(t=5.0)) is None                       # clear from t=5
    assert m.step(inputs(t=7.9)) is None
    tr = m.step(inputs(t=8.0))
    assert (tr.target, tr.cause) == (Mode.RETURN, Cause.THREAT_CLEARED)  # back to what it interrupted


def test_deferred_battery_and_link_act_after_the_emergency():
    m = machine(Mode.PATROL)
    m.step(inputs(t=0.0, tube_alert=True))
    assert m.step(inputs(t=1.0, battery=0.05)) is None
    assert m.step(inputs(t=4.0, battery=0.05)).cause is Cause.THREAT_CLEARED
    assert m.step(inputs(t=4.1, battery=0.05)).cause is Cause.BATTERY_CRITICAL


@pytest.mark.parametrize(("cause_inputs", "field", "action"), [
    (inputs(healthy=False), "disabled_action_fault", "hold"),
    (inputs(battery=0.01), "disabled_action_battery", "hold"),
    (inputs(link_ok=False), "disabled_action_link", "land"),
    (inputs(command=Command.DISABLE), "disabled_action_command", "land"),
])
def test_disabled_action_follows_the_configuration_per_cause(cause_inputs, field, action):
    m = ModeMachine(dataclasses.replace(CFG, **{field: action}))
    m.mode = Mode.PATROL
    m.step(cause_inputs)
    assert m.mode is Mode.DISABLED and m.disabled_action == action


def test_a_full_mission_cycle():
    m = ModeMachine(CFG)
    seq = [inputs(t=0.0, height=0.0), inputs(t=10.0, height=30.0), inputs(t=50.0, command=Command.RETURN),
           inputs(t=80.0, at_home=True), inputs(t=110.0, height=0.1)]
    targets = [m.step(i).target for i in seq]
    assert targets == [Mode.TAKEOFF, Mode.PATROL, Mode.RETURN, Mode.LAND, Mode.IDLE]
    assert [tr.cause for tr in m.history] == [Cause.ASSIGNMENT, Cause.TAKEOFF_COMPLETE, Cause.COMMAND_RETURN,
                                              Cause.HOME_REACHED, Cause.LANDED]


@pytest.mark.parametrize("cmd", [Command.START, Command.RETURN, Command.LAND, Command.DISABLE, Command.RESET])
def test_accepts_agrees_with_what_step_does(cmd):
    """Oracle: for every mode, accepts(cmd) is True exactly when step() with that command leaves the mode
    (inputs chosen so that no other guard fires: on the ground for IDLE/DISABLED, mid-air otherwise)."""
    for mode in Mode:
        m = machine(mode)
        ok, reason = m.accepts(cmd)
        ground = mode in (Mode.IDLE, Mode.DISABLED)
        inp = inputs(height=0.0 if ground else 10.0, has_assignment=False, command=cmd,
                     tube_alert=mode is Mode.EMERGENCY_AVOID)
        moved = m.step(inp) is not None
        assert ok == moved, (mode, cmd, reason)
        assert ok or reason


@pytest.mark.parametrize(("lost", "cause"), [({"link_ok": False}, Cause.LINK_LOST),
                                             ({"traffic_ok": False}, Cause.TRAFFIC_LOST)])
def test_a_hold_for_a_lost_link_or_traffic_feed_resumes_patrol_once_both_are_back(lost, cause):
    m = machine(Mode.PATROL)
    assert m.step(inputs(t=1.0, **lost)).cause is cause and m.disabled_action == "hold"
    assert m.step(inputs(t=2.0, **lost)) is None                                  # still lost: keep holding
    assert m.step(inputs(t=3.0, traffic_ok=False)) is None                        # not both back yet
    tr = m.step(inputs(t=4.0))
    assert (tr.source, tr.target, tr.cause) == (Mode.DISABLED, Mode.PATROL, Cause.RECOVERED)


@pytest.mark.parametrize(("config", "start_inputs", "back"), [
    ({"disabled_action_link": "land"}, {"link_ok": False}, {}),          # landing was chosen: no way back
    ({}, {"battery": 0.05}, {"battery": 0.05}),                          # other causes do not recover
    ({}, {"healthy": False}, {"healthy": True}),
    ({}, {"command": Command.DISABLE}, {}),
])
def test_no_recovery_from_other_causes_or_a_landing(config, start_inputs, back):
    m = ModeMachine(dataclasses.replace(CFG, **config))
    m.mode = Mode.PATROL
    assert m.step(inputs(t=1.0, **start_inputs)).target is Mode.DISABLED
    assert m.step(inputs(t=2.0, **back)) is None and m.mode is Mode.DISABLED


def test_a_landed_hold_does_not_take_off_again_by_itself():
    m = machine(Mode.PATROL)
    m.step(inputs(t=1.0, link_ok=False))
    assert m.step(inputs(t=2.0, height=0.1)) is None and m.mode is Mode.DISABLED


def test_a_lost_link_supersedes_a_lost_traffic_feed_and_its_action_applies():
    m = ModeMachine(dataclasses.replace(CFG, disabled_action_link="land"))
    m.mode = Mode.PATROL
    assert m.step(inputs(t=1.0, traffic_ok=False)).cause is Cause.TRAFFIC_LOST and m.disabled_action == "hold"
    tr = m.step(inputs(t=3.0, traffic_ok=False, link_ok=False))
    assert (tr.source, tr.target, tr.cause) == (Mode.DISABLED, Mode.DISABLED, Cause.LINK_LOST)
    assert m.disabled_action == "land" and m.step(inputs(t=4.0, traffic_ok=False, link_ok=False)) is None
