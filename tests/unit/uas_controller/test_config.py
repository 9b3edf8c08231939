"""Controller config: YAML defaults agree with the dataclass defaults; bad values name their field."""

import pytest
import yaml

from uas_controller.config import (
    CarrotConfig,
    ControllerConfig,
    MinimaConfig,
    ModesConfig,
    PotentialConfig,
    load_controller_config,
    to_dict,
)


def test_packaged_yaml_equals_dataclass_defaults():
    assert load_controller_config() == ControllerConfig()


def test_roundtrip_through_yaml(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump(to_dict(ControllerConfig(separation=7.0))))
    assert load_controller_config(str(path)).separation == 7.0


@pytest.mark.parametrize(("build", "field"), [
    (lambda: PotentialConfig(agent_push=-1.0), "potential.agent_push"),
    (lambda: PotentialConfig(min_axis=0.0), "potential.min_axis"),
    (lambda: PotentialConfig(min_axis=float("nan")), "potential.min_axis"),
    (lambda: CarrotConfig(resume_range=20.0), "carrot.resume_range"),
    (lambda: MinimaConfig(window=0.0), "minima.window"),
    (lambda: ModesConfig(battery_critical=0.5), "modes.battery_critical"),
    (lambda: ModesConfig(disabled_action_link="crash"), "modes.disabled_action_link"),
    (lambda: ModesConfig(auto_takeoff="yes"), "modes.auto_takeoff"),
    (lambda: ModesConfig(escape="run"), "modes.escape"),
    (lambda: ModesConfig(conflict_lookahead=-1.0), "modes.conflict_lookahead"),
    (lambda: ModesConfig(conflict_vertical=0.0), "modes.conflict_vertical"),
    (lambda: ControllerConfig(separation=0.0), "controller.separation"),
    (lambda: ControllerConfig.from_dict({"carrot": {"sped": 1.0}}), "carrot.sped"),
    (lambda: ControllerConfig.from_dict({"carot": {}}), "controller.carot"),
    (lambda: ControllerConfig.from_dict({"schema_version": 2}), "controller.schema_version"),
])
def test_invalid_values_name_the_field(build, field):
    with pytest.raises(ValueError, match=field.replace(".", r"\.")):
        build()
