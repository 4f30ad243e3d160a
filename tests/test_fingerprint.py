"""The physics/observation fingerprint (cabletow_env.fingerprint) against hand-written rules and hashes."""

import hashlib

from cabletow_env import cabletow_v0
from cabletow_env.fingerprint import env_fingerprint, fingerprint_diff, fingerprint_hash


def _fp(**kw):
    return env_fingerprint(cabletow_v0.parallel_env(scenario="open_field", **kw))


def test_the_fingerprint_records_the_cable_thresholds_the_friction_and_the_lidar_range():
    """Defaults (configs/defaults.yaml): taut at 0.995 l0, slack below 0.98 l0, mu_tan 0.5, mu_tor 0.1 m,
    LiDAR range 6 m.  Changing any one of them is named, with the default first."""
    base = _fp()
    assert base["cables"] == {"taut_on": 0.995, "slack_off": 0.98}
    assert base["physics"]["load"]["mu_tan"] == 0.5 and base["physics"]["load"]["mu_tor"] == 0.1
    assert base["observation"]["lidar_range"] == 6.0
    assert fingerprint_diff(base, _fp(cables={"taut_on": 0.99})) == ["cables.taut_on: 0.995 != 0.99"]
    assert fingerprint_diff(base, _fp(physics={"load": {"mu_tan": 0.6}})) == ["physics.load.mu_tan: 0.5 != 0.6"]
    assert fingerprint_diff(base, _fp(lidar_config={"range": 4.0})) == ["observation.lidar_range: 6.0 != 4.0"]


def test_the_diff_names_a_rule_that_one_side_lacks():
    assert fingerprint_diff({"a": 1}, {"a": 1, "b": {"c": 2}}) == ["b.c: '<absent>' != 2"]
    assert fingerprint_diff({"a": 1, "b": 2}, {"a": 1}) == ["b: 2 != '<absent>'"]


def test_the_diff_names_every_differing_rule_and_list_entry():
    """Two rules differ, and a list differs at index 2 (its first difference) and at 3."""
    a = {"x": 1.0, "y": {"z": [1, 2, 3, 4]}, "w": "s"}
    b = {"x": 2.0, "y": {"z": [1, 2, 5, 6]}, "w": "s"}
    assert fingerprint_diff(a, b) == ["x: 1.0 != 2.0", "y.z[2]: 3 != 5"]
    assert fingerprint_diff(a, {**b, "y": {"z": [1, 2]}}) == ["x: 1.0 != 2.0", "y.z: 4 entries != 2"]


def test_the_hash_is_sha256_of_the_canonical_json_whatever_the_key_order():
    """{"b": 2, "a": [1, 2]} -> '{"a":[1,2],"b":2}' (sorted keys, no spaces): its SHA-256, 16 hex digits."""
    want = hashlib.sha256(b'{"a":[1,2],"b":2}').hexdigest()[:16]
    assert fingerprint_hash({"b": 2, "a": [1, 2]}) == want == fingerprint_hash({"a": [1, 2], "b": 2})
