"""Model checking the mode machine: the export follows modes.RULES, Storm proves the spec on the shipped table,
every property fails (with a trace in mode names) on a table broken for it, and the model contains every run of
the runtime machine (the abstraction is an over-approximation: what holds on the model holds for the code)."""

import dataclasses
from typing import ClassVar

import numpy as np
import pytest

from uas_controller import mode_model as mm
from uas_controller import model_check as mc
from uas_controller.config import ModesConfig
from uas_controller.modes import RESUME, RULES, Cause, Command, Guard, Mode, ModeInputs, ModeMachine, Rule

G = Guard
EA = Mode.EMERGENCY_AVOID
CFG = ModesConfig()
RATE = 10.0
PROPS = mc.load_spec(mm.spec_text())


@pytest.fixture(scope="module")
def storm():
    return mc.stormpy()   # installs the checker on first use (scripts/install-checker.sh)


def check(rules=RULES, config=CFG, text=None, only=None):
    props = [p for p in PROPS if only is None or p.name == only]
    _, results = mc.check(text or mm.export(config, RATE, rules), props, mm.describe)
    return {r.prop.name: r for r in results}


@pytest.fixture(scope="module")
def shipped(storm):
    return check()


def replaced(index: int, **changes) -> tuple[Rule, ...]:
    rules = list(RULES)
    rules[index] = dataclasses.replace(rules[index], **changes)
    return tuple(rules)


def rule_index(target, cause) -> int:
    return next(i for i, r in enumerate(RULES) if r.target == target and r.cause is cause)


def without(index: int) -> tuple[Rule, ...]:
    return RULES[:index] + RULES[index + 1:]


# ---- the export follows the code ---------------------------------------------------------------------------
def test_every_rule_of_the_table_is_in_the_model():
    """No rule is shadowed by the ones above it: each fires for some valuation of the guards."""
    text = mm.export(CFG, RATE)
    for i, r in enumerate(RULES):
        if r.sources:
            assert f"// rule {i}: " in text, f"rule {i} ({r.cause.name}) never fires"


@pytest.mark.parametrize("change", ["drop", "retarget", "guard"])
def test_a_change_to_the_table_changes_the_model(change):
    """(A guard on a free input alone may leave the model as it was: the model lets that input take every value
    at every step anyway, so no property can depend on it.)"""
    i = rule_index(Mode.LAND, Cause.HOME_REACHED)
    rules = {"drop": without(i), "retarget": replaced(i, target=Mode.IDLE),
             "guard": replaced(i, unless=frozenset({G.ON_GROUND}))}[change]
    assert mm.export(CFG, RATE, rules) != mm.export(CFG, RATE)


def test_the_timers_are_the_configured_bounds_in_control_periods():
    text = mm.export(dataclasses.replace(CFG, alert_hold_time=2.0, takeoff_timeout=45.0), 20.0)
    assert "const int HOLD = 40;" in text and "const int TAKEOFF_LIMIT = 900;" in text
    assert mm.periods(0.3, 10.0) == 3 and mm.periods(0.0, 10.0) == 0


def test_a_timer_read_where_the_model_does_not_keep_it_is_refused():
    rules = (*RULES, Rule(frozenset({Mode.PATROL}), Mode.LAND, Cause.COMMAND_LAND, frozenset({G.HOLD_ELAPSED})))
    with pytest.raises(ValueError, match="HOLD_ELAPSED"):
        mm.export(CFG, RATE, rules)


def test_a_disabling_rule_without_a_hold_or_land_action_is_refused():
    rules = (Rule(frozenset({Mode.PATROL}), Mode.DISABLED, Cause.BATTERY_LOW, frozenset({G.BATTERY_LOW})), *RULES)
    with pytest.raises(ValueError, match="BATTERY_LOW"):
        mm.export(CFG, RATE, rules)


def test_the_runtime_runs_the_table_it_is_given():
    broken = without(rule_index(EA, Cause.TUBE_ALERT))
    m = ModeMachine(CFG, mode=Mode.PATROL, rules=broken)
    assert m.step(ModeInputs(t=0.0, height=30.0, tube_alert=True)) is None


# ---- the shipped machine -----------------------------------------------------------------------------------
def test_the_shipped_machine_satisfies_its_spec(shipped):
    results = shipped
    for name, r in results.items():
        print(name, "holds" if r.holds else "violated", *r.trace, sep="\n  ")
    assert {n for n, r in results.items() if not r.as_expected} == set()
    assert {n for n, r in results.items() if not r.holds} == {"patrol_only_after_takeoff",
                                                              "nmac_reaches_holding_agent"}


def test_the_documented_violations_show_their_cause(shipped):
    results = shipped
    recovered = results["patrol_only_after_takeoff"].trace
    assert recovered[-2].startswith("DISABLED") and "cause=LINK_LOST" in recovered[-2]
    assert recovered[-1].startswith("PATROL") and "cause=RECOVERED" in recovered[-1]
    held = results["nmac_reaches_holding_agent"].trace
    assert held[-2].startswith("DISABLED") and "tube_alert" in held[-2] and held[-1].startswith("DISABLED")


# ---- every property can fail -------------------------------------------------------------------------------
MUTATIONS = {
    "emergency_left_while_alerted": (
        (RULES[0], Rule(frozenset({EA}), Mode.PATROL, Cause.THREAT_CLEARED, frozenset({G.TUBE_ALERT})), *RULES[1:]),
        "nmac_keeps_emergency"),
    "no_exit_from_takeoff": (
        tuple(dataclasses.replace(r, sources=r.sources - {Mode.TAKEOFF}) for r in RULES), "land_or_disabled_reachable"),
    "tube_alert_ignored": (without(rule_index(EA, Cause.TUBE_ALERT)), "nmac_to_emergency_in_one_period"),
    "link_loss_ignored": (without(rule_index(Mode.DISABLED, Cause.LINK_LOST)), "link_loss_disables"),
    "recovers_while_lost": (replaced(rule_index(Mode.PATROL, Cause.RECOVERED), unless=frozenset({G.ON_GROUND})),
                            "no_flight_while_link_lost"),
    "hold_timer_skipped": (replaced(rule_index(RESUME, Cause.THREAT_CLEARED), when=frozenset()), "hold_not_early"),
    "emergency_never_ends": (without(rule_index(RESUME, Cause.THREAT_CLEARED)), "hold_not_late"),
    "takeoff_timeout_removed": (without(rule_index(Mode.DISABLED, Cause.TAKEOFF_TIMEOUT)), "takeoff_bounded"),
    "takeoff_times_out_at_once": (replaced(rule_index(Mode.DISABLED, Cause.TAKEOFF_TIMEOUT), when=frozenset()),
                                  "takeoff_not_early"),
}


@pytest.mark.parametrize("mutation", sorted(MUTATIONS))
def test_a_broken_table_is_caught_with_a_counterexample(storm, mutation):
    rules, prop = MUTATIONS[mutation]
    # with a hold time (the shipped one is 0 since #17: EMERGENCY_AVOID ends at once), so that a skipped hold timer
    # is a reachable violation
    result = check(rules, config=dataclasses.replace(CFG, alert_hold_time=3.0), only=prop)[prop]
    print(f"{mutation}: {prop} violated", *result.trace, sep="\n  ")
    assert not result.holds
    assert result.trace and result.trace[0].startswith("IDLE")
    assert all(line.split()[0] in Mode.__members__ for line in result.trace)


def test_no_exit_from_takeoff_is_a_trap_reached_through_takeoff(storm):
    prop = "land_or_disabled_reachable"
    result = check(MUTATIONS["no_exit_from_takeoff"][0], only=prop)[prop]
    assert [line.split()[0] for line in result.trace] == ["IDLE", "TAKEOFF"]


def test_a_state_without_a_next_step_is_a_deadlock(storm):
    text = "\n".join(line for line in mm.export(CFG, RATE).splitlines() if "[step] mode=LAND " not in line)
    result = check(text=text, only="no_deadlock")["no_deadlock"]
    assert not result.holds and result.trace[-1].startswith("LAND")


def test_the_takeoff_bound_is_tight(storm):
    """One period less than takeoff_timeout is not a bound: the checker finds the run that times out."""
    prop = mc.Property("tight", "Pmax<=0 [ F (mode=TAKEOFF & climb=1 & !(Pmin>=1 [ F<=TAKEOFF_LIMIT-1 "
                                "mode!=TAKEOFF ])) ]", "")
    _, (result,) = mc.check(mm.export(CFG, RATE), [prop], mm.describe)
    assert not result.holds


# ---- the model contains the runtime's runs -----------------------------------------------------------------
def _abstract(m: ModeMachine, inp: ModeInputs, dt: float, p: mm.ModelParameters) -> tuple:
    """The model state the runtime machine is in before stepping on ``inp``."""
    clear = 0
    if m.mode is EA and m._clear_since is not None:
        clear = min(round((inp.t - m._clear_since) / dt), p.hold)
    climb = min(round((inp.t - m.since) / dt), p.takeoff) if m.mode is Mode.TAKEOFF else 0
    resume = m.resume_mode.value if m.mode is EA else Mode.PATROL.value
    return (m.mode.value, m.cause.value, resume, clear, climb, inp.tube_alert, inp.aircraft_well_clear,
            not inp.link_ok, inp.height <= CFG_SHORT.landed_altitude)


CFG_SHORT = dataclasses.replace(CFG, alert_hold_time=0.5, takeoff_timeout=2.0)


class _World:
    """A random but plausible world for the runtime machine: the height follows the mode (climbs in TAKEOFF,
    descends in LAND and a landing DISABLED), the battery drains in flight and is replaced on the ground, and
    alerts, faults, link and traffic-feed losses come and go, each flag changing state rarely."""

    # probability per step of becoming True, of becoming False
    RATES: ClassVar[dict[str, tuple[float, float]]] = {
        "tube_alert": (0.02, 0.1), "aircraft_well_clear": (0.02, 0.1), "healthy": (0.1, 0.003),
        "link_ok": (0.1, 0.01), "traffic_ok": (0.1, 0.01), "has_assignment": (0.05, 0.02), "at_home": (0.05, 0.1)}

    def __init__(self, rng: np.random.Generator):
        self.rng, self.height, self.battery = rng, 0.0, 1.0
        self.flags = {"tube_alert": False, "aircraft_well_clear": False, "healthy": True, "link_ok": True,
                      "traffic_ok": True, "has_assignment": False, "at_home": False}

    def inputs(self, t: float, m: ModeMachine) -> ModeInputs:
        rng = self.rng
        for name, (up, down) in self.RATES.items():
            if rng.random() < (down if self.flags[name] else up):
                self.flags[name] = not self.flags[name]
        landing = m.mode is Mode.LAND or (m.mode is Mode.DISABLED and m.disabled_action == "land")
        if m.mode is Mode.TAKEOFF and rng.random() < 0.7:
            self.height = min(self.height + 2.0, 30.0)
        elif landing or (m.mode is EA and rng.random() < 0.05):
            self.height = max(self.height - 2.0, 0.0)
        if self.height > 0.0:
            self.battery = max(self.battery - rng.choice([0.0, 0.004, 0.2], p=[0.5, 0.49, 0.01]), 0.0)
        elif rng.random() < 0.05:
            self.battery = rng.uniform(0.26, 1.0)
        command = Command(int(rng.integers(1, 6))) if rng.random() < 0.04 else Command.NONE
        return ModeInputs(t=t, height=self.height, battery=float(self.battery), command=command, **self.flags)


def test_every_runtime_step_is_a_transition_of_the_model(storm):
    """3 × 4000 steps of the runtime machine in a random world, at 10 Hz on the node's clock: each step,
    abstracted, is a transition Storm's model has, and together the runs take every cause of the table."""
    dt = 0.1
    p = mm.ModelParameters.from_config(CFG_SHORT, RATE)
    built = mc.build(mm.export(CFG_SHORT, RATE), PROPS[:1])
    keys = ("mode", "cause", "resume", "clear", "climb", "tube_alert", "well_clear", "link_lost", "on_ground")
    index = {tuple(v[k] for k in keys): s for s in range(built.states) if (v := built.valuation(s))}
    causes = set()
    for seed in (2, 3, 6):   # chosen so that together the runs take every cause (one run takes 33-61 transitions)
        m, world = ModeMachine(CFG_SHORT), _World(np.random.default_rng(seed))
        inp = world.inputs(0.0, m)
        state = index[_abstract(m, inp, dt, p)]
        for k in range(1, 4000):
            m.step(inp)
            inp = world.inputs(k * 100_000_000 * 1e-9, m)   # the agent node's clock: nanoseconds × 1e-9
            nxt = _abstract(m, inp, dt, p)
            assert nxt in index, (seed, k, nxt)
            assert index[nxt] in built.successors(state), (seed, k, inp, m.history[-1:])
            state = index[nxt]
        causes |= {tr.cause for tr in m.history}
    assert causes == set(Cause) - {Cause.NONE}


@pytest.mark.parametrize("start_ns", [5_100_000_000, 0, 123_400_000_000])
def test_the_timers_expire_at_the_period_the_model_says_on_node_clock_stamps(start_ns):
    """The agent node's time is nanoseconds × 1e-9: 8.1 − 5.1000000000000005 < 3.0, and the hold ended one period
    late (found by the model's hold_not_late against the runtime). The guards allow for float rounding."""
    period = 100_000_000
    hold = mm.periods(CFG.alert_hold_time, RATE)
    m = ModeMachine(CFG, mode=Mode.PATROL)
    m.step(ModeInputs(t=(start_ns - period) * 1e-9, height=30.0, tube_alert=True))
    for k in range(hold):
        assert m.step(ModeInputs(t=(start_ns + k * period) * 1e-9, height=30.0)) is None
    tr = m.step(ModeInputs(t=(start_ns + hold * period) * 1e-9, height=30.0))
    assert tr is not None and tr.cause is Cause.THREAT_CLEARED
    # and the take-off timeout after exactly takeoff_timeout
    m = ModeMachine(CFG)
    m.step(ModeInputs(t=start_ns * 1e-9, height=0.0, command=Command.START))
    limit = mm.periods(CFG.takeoff_timeout, RATE)
    for k in range(1, limit):
        assert m.step(ModeInputs(t=(start_ns + k * period) * 1e-9, height=5.0)) is None
    tr = m.step(ModeInputs(t=(start_ns + limit * period) * 1e-9, height=5.0))
    assert tr is not None and tr.cause is Cause.TAKEOFF_TIMEOUT
