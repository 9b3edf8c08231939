"""`uas-verify`: model-check the mode machine and the planner–agent protocol with Storm (docs/model-checking.md).

    uas-verify [--controller-config PATH] [--control-rate 10] [--agents 3] [--corridors 2] [--write-models DIR]

Regenerates both models from the code and the configuration, checks every property of the packaged spec files
and prints each with its result; a violated property prints its counterexample in mode names. Exit code 0 when
every result is the one the spec expects (the documented violations included), 1 otherwise.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from uas_controller import detection_model, mode_model, model_check, protocol_model
from uas_controller.config import AgentNodeConfig, load_controller_config
from uas_sim.traffic.adsb_model import AdsbConfig
from uas_sim.traffic.radar_model import RadarConfig
from uas_sim.traffic.tracker import TrackerConfig

# [s] warning an agent needs before an NMAC entry: 30 m / 2 m/s climb out of the NMAC volume + detection and
# reaction (uas_bringup.campaign.LATE_WARNING_S, docs/campaign.md "Metrics")
REQUIRED_WARNING = 20.0


def _report(title: str, built: model_check.CheckedModel, results: list[model_check.Result]) -> bool:
    print(f"== {title}: {built.states} states, built in {built.build_cpu:.2f} s CPU")
    for r in results:
        verdict = "holds" if r.holds else "VIOLATED"
        note = "" if r.as_expected else "   <-- not as the spec expects"
        known = "" if r.prop.expect_holds else " (documented)"
        print(f"  {r.prop.name:<34} {verdict}{known}  [{r.cpu:.2f} s]{note}")
        if r.trace:
            print("      counterexample:")
            for k, line in enumerate(r.trace):
                print(f"      {k:>3}  {line}")
    return all(r.as_expected for r in results)


def _detection(deadline: float) -> None:
    """The quantitative part: P(no confirmed track ``deadline`` s after an aircraft appears in the look-ahead)."""
    print(f"== detection: P(not tracked {deadline:.1f} s after appearing inside the look-ahead) "
          f"= look-ahead − {REQUIRED_WARNING:g} s warning − picture and control latency")
    adsb, radar = AdsbConfig(), RadarConfig()
    for name, (text, steps) in (("ADS-B", detection_model.adsb_dtmc(adsb, deadline)),
                                ("radar only", detection_model.radar_dtmc(radar, TrackerConfig().confirm_hits,
                                                                          deadline))):
        p = detection_model.late_probability(text, steps)
        print(f"  {name:<10} {steps:>3} {'squitters' if name == 'ADS-B' else 'looks'}: "
              f"{'< 1e-15' if p < 1e-15 else f'{p:.3g}'}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="uas-verify", description=__doc__.split("\n\n")[0])
    ap.add_argument("--controller-config", default=None, help="controller YAML ('' / absent: packaged)")
    ap.add_argument("--control-rate", type=float, default=AgentNodeConfig().control_rate, help="[Hz]")
    ap.add_argument("--agents", type=int, default=3, help="agents in the protocol model")
    ap.add_argument("--corridors", type=int, default=2, help="corridors in the protocol model")
    ap.add_argument("--publish-latency", type=float, default=0.5, help="[s] traffic picture period (publish_rate 2 Hz)")
    ap.add_argument("--write-models", type=Path, default=None, help="also write the PRISM models here")
    args = ap.parse_args(argv)
    try:
        from uas_planner.config import PlannerConfig
    except ImportError:  # the planner package is not installed: its defaults, as docs/planner.md states them
        planner = {"period": 1.0, "agent_timeout": 2.0}
    else:
        planner = {f: getattr(PlannerConfig(), f) for f in ("period", "agent_timeout")}
    modes = load_controller_config(args.controller_config or None).modes
    t0 = time.process_time()
    machine = mode_model.export(modes, args.control_rate)
    protocol = protocol_model.export(args.agents, args.corridors, link_timeout=modes.link_timeout,
                                     link_action=modes.disabled_action_link, **planner)
    if args.write_models:
        args.write_models.mkdir(parents=True, exist_ok=True)
        (args.write_models / "mode_machine.prism").write_text(machine)
        (args.write_models / "agent_loss.prism").write_text(protocol)
    ok = _report(f"mode machine (control rate {args.control_rate:g} Hz, alert_hold_time {modes.alert_hold_time} s, "
                 f"takeoff_timeout {modes.takeoff_timeout} s)",
                 *model_check.check(machine, model_check.load_spec(mode_model.spec_text()), mode_model.describe))
    ok &= _report(f"planner-agent protocol ({args.agents} agents, {args.corridors} corridors, "
                  f"{', '.join(f'{k} {v} s' for k, v in planner.items())}, link_timeout {modes.link_timeout} s)",
                  *model_check.check(protocol, model_check.load_spec(protocol_model.spec_text()),
                                     protocol_model.describe(args.agents)))
    _detection(modes.conflict_lookahead - REQUIRED_WARNING - args.publish_latency - 1.0 / args.control_rate)
    print(f"{'all results as the specs expect' if ok else 'UNEXPECTED RESULTS'} "
          f"({time.process_time() - t0:.1f} s CPU)")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())

