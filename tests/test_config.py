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


def test_custom_attachments_must_lie_on_the_loads_faces():
    """The 0.5 x 0.5 m load's faces are |x| = 0.25 (for |y| <= 0.25) and |y| = 0.25 (for |x| <= 0.25).  (0.25, 0.1) on
    the front face and (-0.1, -0.25) on the right face are accepted and become the cables' attachments;
    (0.25, 0.6) lies on the front face's line but 0.35 m beyond the corner, (0.1, 0.1) inside the box, and
    (0.4, 0.25) on the left face's line 0.15 m past the corner: each is refused naming its index."""
    import pytest

    from cabletow_env.config import ConfigError

    ok = [[0.25, 0.1], [-0.1, -0.25]]
    env = cabletow_v0.parallel_env(scenario="open_field", n_robots=2, physics={"attachments": ok}, lidar=False)
    assert env.unwrapped.params.attachments == ((0.25, 0.1), (-0.1, -0.25))
    for bad in ([0.25, 0.6], [0.1, 0.1], [0.4, 0.25]):
        with pytest.raises(ConfigError, match=r"physics.attachments\[1\].*is not on the load's surface"):
            cabletow_v0.parallel_env(scenario="open_field", n_robots=2, physics={"attachments": [ok[0], bad]},
                                     lidar=False)


def test_an_integer_setting_takes_a_whole_float_and_refuses_a_fraction():
    """physics.substeps is an integer (10 in configs/defaults.yaml): 4.0 is taken as the integer 4 (physics step
    0.05 / 4 = 0.0125 s); 4.5 is refused instead of being cut to 4."""
    import pytest

    from cabletow_env.config import ConfigError

    p = cabletow_v0.parallel_env(scenario="open_field", physics={"substeps": 4.0}, lidar=False).unwrapped.params
    assert p.substeps == 4 and isinstance(p.substeps, int) and p.physics_dt == 0.0125
    with pytest.raises(ConfigError, match=r"physics.substeps: expected an integer, got 4.5"):
        cabletow_v0.parallel_env(scenario="open_field", physics={"substeps": 4.5}, lidar=False)
