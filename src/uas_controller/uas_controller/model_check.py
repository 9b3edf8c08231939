"""Checks a PRISM-language model against a property file with Storm (stormpy), with counterexample traces.

Every property of a spec file is an invariant ``Pmax<=0 [ F φ ]`` — no behaviour of the environment reaches a
state where φ holds — with φ a state formula that may nest ``Pmax>0 [ X ψ ]`` (ψ can happen next), ``Pmax>0 [ F ψ ]``
(ψ is reachable) or ``Pmin>=1 [ F<=k ψ ]`` (ψ happens within k steps whatever the environment does). When one
fails, the trace is a shortest path in the model Storm built from the initial state to a φ state (and, for an
``X ψ``, one step on into ψ), each state printed by the caller's ``describe``.

Storm is installed on first use (``scripts/install-checker.sh``, pinned in ``requirements/checker.txt``): it is a
49 MB wheel that only verification needs.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
import tempfile
import time
from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType
from typing import Any

INSTALLER = Path(__file__).resolve().parents[3] / "scripts" / "install-checker.sh"
_INVARIANT = re.compile(r"^Pmax<=0 \[ F (?P<phi>.*) \]$")
_NEXT = re.compile(r"Pmax>0 \[ X (?P<psi>.*?) \]")


def stormpy() -> ModuleType:
    """The stormpy module, installed into this interpreter's environment on first use."""
    try:
        import stormpy as sp
    except ImportError:
        if not INSTALLER.is_file():
            raise ImportError("stormpy is not installed: pip install -r requirements/checker.txt") from None
        print(f"[model-check] installing the Storm model checker (stormpy) with {INSTALLER.name} ...",
              file=sys.stderr, flush=True)
        subprocess.run(["bash", str(INSTALLER), sys.executable], check=True)
        import stormpy as sp
    return sp


@dataclass(frozen=True)
class Property:
    name: str
    formula: str
    description: str
    expect_holds: bool = True   # false: a known violation the spec documents (its reason in the description)


@dataclass
class Result:
    prop: Property
    holds: bool
    trace: list[str] = field(default_factory=list)
    cpu: float = 0.0

    @property
    def as_expected(self) -> bool:
        return self.holds == self.prop.expect_holds


def load_spec(text: str) -> list[Property]:
    """Properties of a spec file: the ``//`` comment lines right above a ``"name": formula;`` line describe it;
    a comment line ``// expect: violated`` among them marks a documented violation."""
    props, notes, expect = [], [], True
    for raw in text.splitlines():
        line = raw.strip()
        if line.startswith("//"):
            note = line[2:].strip()
            if note == "expect: violated":
                expect = False
            elif note:
                notes.append(note)
        elif not line:
            notes, expect = [], True    # a blank line ends a comment block that belongs to no property
        else:
            m = re.fullmatch(r'"(?P<name>\w+)"\s*:\s*(?P<formula>.+);', line)
            if m is None:
                raise ValueError(f"spec line not understood: {line!r}")
            if not _INVARIANT.match(m["formula"]):
                raise ValueError(f"property {m['name']}: must have the form 'Pmax<=0 [ F φ ]', got {m['formula']}")
            props.append(Property(m["name"], m["formula"], " ".join(notes), expect))
            notes, expect = [], True
    return props


@dataclass
class CheckedModel:
    """A model built by Storm, with its state valuations."""

    program: Any
    model: Any
    build_cpu: float

    @property
    def states(self) -> int:
        return self.model.nr_states

    def valuation(self, s: int) -> dict[str, Any]:
        return json.loads(str(self.model.state_valuations.to_json(s)))

    def satisfying(self, formula: str) -> set[int]:
        """States where the state formula holds."""
        sp = stormpy()
        prop = sp.parse_properties(formula, self.program)[0]
        return set(sp.model_checking(self.model, prop).get_truth_values_vector())

    def successors(self, s: int) -> list[int]:
        return [t.column for a in self.model.states[s].actions for t in a.transitions]


def build(program_text: str, props: list[Property]) -> CheckedModel:
    """Build the explicit state space of a PRISM program (deadlocks are kept and labelled "deadlock")."""
    sp = stormpy()
    with tempfile.NamedTemporaryFile("w", suffix=".prism", delete=False) as f:
        f.write(program_text)
    try:
        t0 = time.process_time()
        program = sp.parse_prism_program(f.name)
        formulas = [p.get_raw_formula() for p in sp.parse_properties(";".join(q.formula for q in props), program)]
        options = sp.BuilderOptions(formulas)
        options.set_build_state_valuations()
        model = sp.build_model(program, options=options)
        return CheckedModel(program, model, time.process_time() - t0)
    finally:
        Path(f.name).unlink()


def check(program_text: str, props: list[Property], describe: Callable[[Mapping[str, Any]], str]) -> \
        tuple[CheckedModel, list[Result]]:
    """Check every property on the initial state; a failing one carries its counterexample trace."""
    sp = stormpy()
    built = build(program_text, props)
    init = set(built.model.initial_states)
    results = []
    for prop in props:
        t0 = time.process_time()
        formula = sp.parse_properties(prop.formula, built.program)[0]
        holds = init <= set(sp.model_checking(built.model, formula).get_truth_values_vector())
        trace = [] if holds else _trace(built, prop, init, describe)
        results.append(Result(prop, holds, trace, time.process_time() - t0))
    return built, results


def _trace(built: CheckedModel, prop: Property, init: set[int], describe: Callable[[Mapping[str, Any]], str]) \
        -> list[str]:
    phi = _INVARIANT.match(prop.formula)["phi"]
    path = _shortest_path(built, init, built.satisfying(phi))
    if path and (m := _NEXT.search(phi)):
        nxt = built.satisfying(m["psi"])
        step = next((t for t in built.successors(path[-1]) if t in nxt), None)
        if step is not None:
            path.append(step)
    return [describe(built.valuation(s)) for s in path]


def _shortest_path(built: CheckedModel, sources: set[int], targets: set[int]) -> list[int]:
    parent: dict[int, int | None] = dict.fromkeys(sources)
    queue = deque(sources)
    while queue:
        s = queue.popleft()
        if s in targets:
            path = [s]
            while parent[path[-1]] is not None:
                path.append(parent[path[-1]])
            return path[::-1]
        for t in built.successors(s):
            if t not in parent:
                parent[t] = s
                queue.append(t)
    return []
