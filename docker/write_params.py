"""Write the ROS params file of a scenario for the compose services: the same document `uas-launch` writes
(uas_bringup.launch_plan.params_document), so a compose run and a launcher run configure the nodes alike.

usage: python3 write_params.py [SCENARIO] OUT.yaml     (SCENARIO: packaged name or YAML path; default scenario)
"""

from __future__ import annotations

import sys
from pathlib import Path

import yaml

from uas_bringup.launch_plan import params_document, plan_processes
from uas_bringup.scenario import load_scenario

RECORDING = "/run/uas/recording.mcap"


def main(argv: list[str]) -> int:
    if len(argv) not in (1, 2):
        print(__doc__, file=sys.stderr)
        return 2
    name, out = (None, argv[0]) if len(argv) == 1 else (argv[0] or None, argv[1])
    try:
        scenario = load_scenario(name)
    except ValueError as exc:
        print(f"write_params: {exc}", file=sys.stderr)
        return 2
    doc = params_document(scenario, plan_processes(scenario), recording=RECORDING)
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    Path(out).write_text(yaml.safe_dump(doc, sort_keys=False))
    print(f"{out}: scenario {scenario.name!r}, agents {[a.agent_id for a in scenario.agents]}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
