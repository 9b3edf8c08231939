"""Model checking the planner–agent protocol on agent loss (protocol_model.py): the shipped protocol against its
spec, the documented double flight with its trace, why a recovered agent does not wait for a fresh assignment,
and each property failing on a protocol broken for it."""

import re

import pytest

from uas_controller import model_check as mc
from uas_controller import protocol_model as pm

PROPS = mc.load_spec(pm.spec_text())
TWO_AGENTS_ONE_CORRIDOR = {"agents": 2, "corridors": 1, "period": 1.0, "agent_timeout": 2.0, "link_timeout": 5.0}


@pytest.fixture(scope="module")
def storm():
    return mc.stormpy()


def check(text: str) -> dict[str, mc.Result]:
    return {r.prop.name: r for r in mc.check(text, PROPS, pm.describe(2))[1]}


def test_the_timeouts_are_counted_in_planning_periods():
    text = pm.export(**TWO_AGENTS_ONE_CORRIDOR | {"period": 0.5})
    assert "const int LOST = 4;" in text and "const int DISABLE = 10;" in text


def test_the_shipped_protocol_satisfies_its_spec(storm):
    results = check(pm.export(**TWO_AGENTS_ONE_CORRIDOR))
    for name, r in results.items():
        print(name, "holds" if r.holds else "violated", *r.trace, sep="\n  ")
    assert {n for n, r in results.items() if not r.as_expected} == set()
    assert {n for n, r in results.items() if not r.holds} == {"never_flown_twice"}


SILENT_DOUBLE = mc.Property("silent_double", 'Pmax<=0 [ F ("flown_twice" & up1 & quiet1 > LOST) ]',
                            "agent 1, unheard for more than agent_timeout, flies a corridor another agent flies")


def test_a_silent_agent_flies_on_after_its_corridor_was_handed_over(storm):
    """agent_timeout (2 s) < link_timeout (5 s): the planner gives the corridor away while the agent still patrols."""
    _, (result,) = mc.check(pm.export(**TWO_AGENTS_ONE_CORRIDOR), [SILENT_DOUBLE], pm.describe(2))
    print(*result.trace, sep="\n  ")
    assert not result.holds
    assert re.fullmatch(r"agent 1: PATROL\s+unheard [3-4].* flies 1 .*\| agent 2: PATROL .* flies 1 planned 1",
                        result.trace[-1])


def test_with_link_timeout_within_agent_timeout_only_the_recovered_path_is_flown_twice(storm):
    """With link_timeout <= agent_timeout the silent agent is DISABLED before the planner hands over; the double
    flight left is the recovered agent's old path, until its next assignment."""
    text = pm.export(**TWO_AGENTS_ONE_CORRIDOR | {"link_timeout": 2.0})
    _, (silent,) = mc.check(text, [SILENT_DOUBLE], pm.describe(2))
    assert silent.holds
    recovered = check(text)["never_flown_twice"]
    assert not recovered.holds and "unheard 0" in recovered.trace[-1]


def test_waiting_for_a_fresh_assignment_would_lose_the_agent_for_good(storm):
    results = check(pm.export(**TWO_AGENTS_ONE_CORRIDOR, recover_needs_assignment=True))
    result = results["recovery_possible"]
    print(*result.trace, sep="\n  ")
    assert not result.holds and "agent 1: DISABLED" in result.trace[-1]


BROKEN = {
    "lost_agent_keeps_its_plan": (r"formula keep(\d) = active\d & ", r"formula keep\1 = ", "silent_agent_dropped"),
    "no_exclusive_claim": (r"formula new2 = .*;", "formula new2 = active2 ? 1 : 0;", "never_planned_twice"),
    "no_hand_over": (r"formula new(\d) = keep\d \? plan\d : .*;", r"formula new\1 = keep\1 ? plan\1 : 0;",
                     "handed_over_in_one_period"),
}


@pytest.mark.parametrize("broken", sorted(BROKEN))
def test_a_broken_protocol_is_caught(storm, broken):
    pattern, replacement, prop = BROKEN[broken]
    text, count = re.subn(pattern, replacement, pm.export(**TWO_AGENTS_ONE_CORRIDOR))
    assert count
    result = check(text)[prop]
    print(f"{broken}: {prop} violated", *result.trace, sep="\n  ")
    assert not result.holds and result.trace
