"""Merging user values into the defaults (cabletow_env.config.merge_checked): open mappings such as the load
presets add and override entries without dropping the shipped ones."""

from cabletow_env import cabletow_v0
from cabletow_env.config import load_defaults, merge_checked


def test_a_new_load_preset_is_added_beside_the_shipped_ones():
    """configs/defaults.yaml ships nominal (1 kg) and heavy (5 kg).  physics.load_presets is an open mapping, so
    {"light": {"mass": 0.5}} adds a third preset, and {"heavy": {"mass": 8.0}} replaces heavy's mass only:
    presets light 0.5, nominal 1.0, heavy 5.0 in the first merge and nominal 1.0, heavy 8.0 in the second.
    Replacing the whole mapping with the user's would leave only the user's presets, and load="heavy" beside
    a new "light" preset would be an unknown preset."""
    merged = merge_checked(load_defaults(), {"physics": {"load_presets": {"light": {"mass": 0.5}}}},
                           open_keys=("load_presets",))
    assert merged["physics"]["load_presets"] == {"nominal": {"mass": 1.0}, "heavy": {"mass": 5.0},
                                                 "light": {"mass": 0.5}}
    merged = merge_checked(load_defaults(), {"physics": {"load_presets": {"heavy": {"mass": 8.0}}}},
                           open_keys=("load_presets",))
    assert merged["physics"]["load_presets"] == {"nominal": {"mass": 1.0}, "heavy": {"mass": 8.0}}
    light = {"load_presets": {"light": {"mass": 0.5}}}
    for load, mass in (("light", 0.5), ("heavy", 5.0), ("nominal", 1.0)):
        env = cabletow_v0.parallel_env(scenario="open_field", load=load, physics=light, lidar=False)
        assert env.unwrapped.params.load.mass == mass, load


def test_a_zero_traction_floor_is_a_valid_robot_and_a_negative_one_is_not():
    """physics.robot.f_min_fraction = 0 is the plain linear envelope F(v) = 14 (1 - |v| / 1.2) N: the env builds
    and its robots pull 14 N at rest, 7 N at 0.6 m/s and 0 N at 1.2 m/s and beyond (the default floor 0.2
    would give 2.8 N there).  Only the positive-only checks of masses and lengths refuse 0; -0.1 is refused."""
    import pytest

    from cabletow_env.config import ConfigError

    env = cabletow_v0.parallel_env(scenario="open_field", physics={"robot": {"f_min_fraction": 0.0}}, lidar=False)
    rp = env.unwrapped.params.robot
    assert rp.f_min_fraction == 0.0
    assert [rp.traction(v) for v in (0.0, 0.6, 1.2, 1.5)] == [14.0, 7.0, 0.0, 0.0]
    with pytest.raises(ConfigError, match="f_min_fraction: must be >= 0"):
        cabletow_v0.parallel_env(scenario="open_field", physics={"robot": {"f_min_fraction": -0.1}}, lidar=False)
