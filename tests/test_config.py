"""Configuration files: ROS 2 parameter-file form, defaults, overrides, errors naming the key."""

import pytest

from conftest import ROOT
from hop_sim import config


def test_takeoff_yaml_is_the_paper_setup_the_defaults_encode():
    assert config.load(ROOT / "config" / "takeoff.yaml") == config.DEFAULTS


def test_overrides_parse_as_yaml_and_reach_their_key():
    cfg = config.load(None, ["contact.friction_mu=0.75", "terrain.preset=flat",
                             "contact.youngs_modulus_pa=1e6", "rover.com_offset_m=[0, 0, 0.01]"])
    assert cfg["contact.friction_mu"] == 0.75
    assert cfg["contact.youngs_modulus_pa"] == 1.0e6
    assert cfg["rover.com_offset_m"] == [0.0, 0.0, 0.01]


@pytest.mark.parametrize("override, message", [
    ("contact.friction=0.3", "contact.friction: unknown configuration key"),
    ("contact.friction_mu=abc", "contact.friction_mu = 'abc': must be a number"),
    ("terrain.seed=1.5", "terrain.seed = 1.5: must be an integer"),
    ("rover.com_offset_m=3", "rover.com_offset_m = 3: must be a list of numbers"),
    ("nokey", "expected key.path=value"),
])
def test_bad_overrides_name_the_key(override, message):
    with pytest.raises(config.ConfigError, match=message.replace("(", r"\(").replace("[", r"\[")):
        config.load(None, [override])


def test_a_file_without_ros_parameters_is_rejected_with_its_path(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("rover:\n  mass_kg: 3\n")
    with pytest.raises(config.ConfigError, match="bad.yaml: section 'rover' has no 'ros__parameters'"):
        config.load(bad)
