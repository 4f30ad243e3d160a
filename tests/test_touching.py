"""Contacts in progress: the ``touching`` info, ``contact_time_s`` and the per-step contact shaping.

Geometry (``placed_env`` defaults, as in tests/test_metrics_events.py): the load, 0.5 x 0.5 m, at the origin
facing +x; one robot (0.5 x 0.3 m) on the front cable, attachment (0.25, 0), its centre at 0.25 + 0.98 = 1.23
and its nose at 1.48, facing +x; policy step 0.05 s, full forward command 1 m/s.
"""

import numpy as np
import pytest
from placed import box, placed_env

from agents import train as T
from agents.batched_training import BatchedTrainingEnv
from agents.training_env import TrainingEnv
from cabletow_env.config import ConfigError

FWD, BACK = np.array([1.0, 0.0, 0.0], np.float32), np.array([-1.0, 0.0, 0.0], np.float32)
DT = 0.05
# a wall whose face is at x = 1.8: 0.32 m ahead of the robot's nose
WALL = [box((2.0, 0.0), (0.4, 2.0))]
# a post across the cable (x 0.6 .. 0.7, y -0.15 .. 0.15): 0.35 m ahead of the load's face, 0.53 m behind the
# robot's tail (1.23 - 0.25 = 0.98), so the robot walking on drags the load into it and touches nothing
POST = [box((0.65, 0.0), (0.1, 0.3))]


def _scene(obstacles):
    return {"name": "placed", "bounds": [-5.0, -5.0, 10.0, 5.0], "start": {"x": 0.0, "y": 0.0, "theta": 0.0},
            "goal": {"x": 6.0, "y": 0.0, "tolerance": 0.3},
            "start_noise": {"xy": 0.0, "theta": 0.0, "cable": [0.98, 0.98]}, "obstacles": list(obstacles)}


def test_a_robot_held_against_a_wall_touches_in_every_step_but_begins_one_contact():
    """The robot walks 0.32 m to the wall (at 1 m/s at most: not before the 7th step) and keeps pushing for 4 s:
    from its first touching step on it touches in every step, while a single contact began; the episode's contact
    time is 0.05 s per touching step.  Backing off, it stops touching within 0.15 s and the time stops growing."""
    env = placed_env(n=1, obstacles=WALL)
    env.reset(seed=0)
    touching = []
    for _ in range(80):
        touching.append(env.step({"robot_0": FWD})[4]["robot_0"]["touching"])
    first = touching.index(True)
    assert first >= 6  # 0-based: 6 steps x 0.05 m at most = 0.30 m < 0.32 m
    assert all(touching[first:])
    m = env.unwrapped.episode_metrics()
    assert m["collisions"] == 1 and m["collisions_by_kind"]["robot_obstacle"] == 1
    assert m["contact_time_s"] == pytest.approx(DT * (80 - first), abs=1e-9)
    assert m["contact_time_s"] >= 2.5  # it got there within 1.5 s (dragging the load), then pushed on
    back = [env.step({"robot_0": BACK})[4]["robot_0"]["touching"] for _ in range(20)]
    assert not any(back[3:])
    assert env.unwrapped.episode_metrics()["contact_time_s"] == pytest.approx(DT * (80 - first + sum(back)), abs=1e-9)
    assert env.unwrapped.world.touch.tolist() == [0, 0]


def test_the_load_dragged_into_a_post_counts_as_contact_time_while_no_robot_touches():
    """The load's face reaches the post after 0.35 m; from then on the load presses against it (its count in
    ``world.touch[0]``), the robot's ``touching`` stays False and the contact time grows by 0.05 s per step."""
    env = placed_env(n=1, obstacles=POST)
    env.reset(seed=0)
    load = []
    for _ in range(60):
        info = env.step({"robot_0": FWD})[4]["robot_0"]
        assert not info["touching"]
        load.append(bool(env.unwrapped.world.touch[0] > 0))
    first = load.index(True)
    assert first >= 6 and all(load[first:])
    m = env.unwrapped.episode_metrics()
    assert m["collisions_by_kind"] == {"robot_obstacle": 0, "load_obstacle": 1, "robot_load": 0, "robot_robot": 0}
    assert m["contact_time_s"] == pytest.approx(DT * (60 - first), abs=1e-9)


@pytest.mark.parametrize("obstacles", [WALL, POST], ids=["robot on a wall", "load on a post"])
def test_per_step_contact_shaping_charges_every_touching_step_one_by_one_and_batched(obstacles):
    """own_touching 0.1 per step the robot touches, load_touching 0.25 per step the load touches an obstacle:
    the shaped reward is the plain one less exactly that, step by step, and the batched world's reward row is the
    one-by-one TrainingEnv's bit for bit."""
    cfg = T.resolve_config()
    env_cfg = dict(cfg["env"], scenario=_scene(obstacles), n_robots=1, lidar=False)
    kw = {"own_touching": 0.1, "load_touching": 0.25}
    plain, shaped = TrainingEnv(env_cfg, cfg["observation"]), TrainingEnv(env_cfg, cfg["observation"], **kw)
    batch = BatchedTrainingEnv([TrainingEnv(env_cfg, cfg["observation"], **kw)])
    for e in (plain, shaped, batch):
        e.reset(seed=1)
    charged = 0.0
    for _ in range(40):
        _, r0, *_ = plain.step({"robot_0": FWD})
        _, r1, _, _, infos = shaped.step({"robot_0": FWD})
        _, rb, *_ = batch.step(FWD[None, None])
        robot = bool(infos["robot_0"]["touching"])
        load = bool(shaped.inner.unwrapped.world.touch[0] > 0)
        assert r0["robot_0"] - r1["robot_0"] == pytest.approx(0.1 * robot + 0.25 * load, abs=1e-12)
        assert rb.shape == (1, 1) and rb[0, 0] == r1["robot_0"]
        charged += 0.1 * robot + 0.25 * load
    assert charged >= 0.1 * 20  # the contact lasted at least 20 steps: pressing is paid for every step


def test_the_touching_shaping_weights_are_checked():
    for key in ("own_touching", "load_touching"):
        with pytest.raises(ConfigError, match=f"shaping.{key} must be a number >= 0"):
            T.resolve_config(sets=[f"shaping.{key}=-0.1"])
        assert T.resolve_config(sets=[f"shaping.{key}=0.05"])["shaping"][key] == 0.05


def test_the_summary_averages_the_contact_time_over_the_episodes_that_record_it():
    from cabletow_env.evaluation import summarize

    base = {"policy": "p", "scenario": "s", "n_robots": 1, "load": "nominal", "success": True, "time_to_goal_s": 5.0,
            "collisions": 0, "min_clearance_m": None, "slack_taut_switches": 0, "effort_ns": 0.0,
            "act_time_s_median": None, "end_reason": "success"}
    rows = [dict(base, contact_time_s=1.0), dict(base, contact_time_s=3.0), dict(base)]  # the last: an older record
    assert summarize(rows)["contact_time_mean_s"] == 2.0
    assert summarize([dict(base)])["contact_time_mean_s"] is None


def test_the_load_clearance_by_hand_axis_aligned_and_turned_45_degrees():
    """The load (0.5 x 0.5 m) at the origin, a box whose lower face is y = 0.35: 0.1 m from the load's top face;
    turned 45 degrees at (0, -0.1), its top corner is at y = -0.1 + 0.25 sqrt 2 = 0.2536 m: 0.0964 m below the face."""
    from cabletow_env.geometry import Clearance

    c = Clearance([np.array([[-0.3, 0.35], [0.3, 0.35], [0.3, 0.55], [-0.3, 0.55]])], [(0.25, 0.25), (0.25, 0.15)])
    far_robot = [9.0, 0.0, 0.0]
    assert c.body(np.array([[0.0, 0.0, 0.0], far_robot]), 0) == pytest.approx(0.1, abs=1e-12)
    assert c.body(np.array([[0.0, -0.1, np.pi / 4], far_robot]), 0) == pytest.approx(0.45 - 0.25 * np.sqrt(2), abs=1e-12)
    # a robot box (half sizes 0.25 x 0.15) at (0, -1): its top face y = -0.85 is 1.2 m below the box's face; the
    # team's clearance is the smaller of the two bodies'
    state = np.array([[0.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    assert c.body(state, 1) == pytest.approx(1.2, abs=1e-12)
    assert c.team(state) == pytest.approx(0.1, abs=1e-12)


@pytest.mark.parametrize("gap,margin", [(0.1, 0.3), (0.2, 0.3), (0.2, 0.5)])
def test_load_near_charges_the_team_by_the_loads_gap_within_the_path_margin(gap, margin):
    """A post beside the load (its face ``gap`` above the load's top face, clear of the cable and the robot), the
    team standing still: every robot pays load_near x (1 - gap / margin) in every step, margin the observation's
    path_margin, one by one and batched (0.2 x 2/3 = 0.1333, 0.2 x 1/3 = 0.0667, 0.2 x 3/5 = 0.12)."""
    post = [box((0.0, 0.25 + gap + 0.1), (0.6, 0.2))]
    cfg = T.resolve_config(sets=[f"observation.path_margin={margin}"])
    env_cfg = dict(cfg["env"], scenario=_scene(post), n_robots=1, lidar=False)
    plain = TrainingEnv(env_cfg, cfg["observation"])
    shaped = TrainingEnv(env_cfg, cfg["observation"], load_near=0.2)
    batch = BatchedTrainingEnv([TrainingEnv(env_cfg, cfg["observation"], load_near=0.2)])
    for e in (plain, shaped, batch):
        e.reset(seed=1)
    still = np.zeros(3, np.float32)
    for _ in range(5):
        _, r0, *_ = plain.step({"robot_0": still})
        _, r1, *_ = shaped.step({"robot_0": still})
        _, rb, *_ = batch.step(still[None, None])
        assert shaped.inner.unwrapped.load_clearance() == pytest.approx(gap, abs=1e-6)
        assert r0["robot_0"] - r1["robot_0"] == pytest.approx(0.2 * (1 - gap / margin), abs=1e-6)
        assert float(np.ravel(rb)[0]) == r1["robot_0"]


def test_batched_load_clearance_measures_only_below_the_bound_asked_for():
    """Two worlds, the post (0.6 x 0.2 m, circumradius 0.316 m) 0.1 m and 1.0 m above the load: asked below 0.2 m,
    the second world's bound (centre 1.45 m away, less 0.316 and the load's 0.354) is 0.78 m, so it reads inf
    unmeasured, the first is measured (0.1 m); without a bound both are; a world without obstacles is inf."""
    from cabletow_env.stages import Worlds

    envs = [placed_env(n=1, obstacles=[box((0.0, 0.25 + g + 0.1), (0.6, 0.2))] if g else []) for g in (0.1, 1.0, 0)]
    for e in envs:
        e.reset(seed=0)
    core = Worlds([e.unwrapped for e in envs])
    np.testing.assert_allclose(core.load_clearance(), [0.1, 1.0, np.inf], atol=1e-12)
    np.testing.assert_allclose(core.load_clearance(below=0.2), [0.1, np.inf, np.inf], atol=1e-12)
    assert envs[0].unwrapped.load_clearance() == core.load_clearance()[0]


def test_the_batched_touching_info_is_each_robots_own_flag_not_the_loads():
    """Two batched worlds, one robot each: in world 0 the robot walks into WALL (0.32 m ahead of its nose), in
    world 1 it drags the load into POST and touches nothing itself.  The batched ``touching`` info of world 0's
    robot turns True from a step >= 6 on (6 steps x 0.05 m = 0.30 m < 0.32 m) and stays True; world 1's robot's
    stays False in every step although its load presses against the post from a step >= 6 on (0.35 m to go).
    Reading the column of the body before (the load's) would report world 1's load contact as the robot's."""
    from cabletow_env.batched import BatchedCableTowEnv

    env = BatchedCableTowEnv(env_fns=[lambda: placed_env(n=1, obstacles=WALL), lambda: placed_env(n=1, obstacles=POST)])
    env.reset(seed=0)
    fwd = np.tile(FWD.astype(float), (2, 1, 1))
    robot, load = [], []
    for _ in range(60):
        infos = env.step(fwd)[4]
        assert infos["touching"].shape == (2, 1)
        robot.append(infos["touching"][:, 0].tolist())
        load.append(bool(env.core.touching[1, 0]))
    wall = [r[0] for r in robot]
    first = wall.index(True)
    assert first >= 6 and all(wall[first:])
    assert not any(r[1] for r in robot)
    first_load = load.index(True)
    assert first_load >= 6 and all(load[first_load:])


def test_a_batched_worlds_next_episode_starts_its_counts_from_zero():
    """One batched world, max_cycles 15, a wall face at x = 1.55, 0.07 m ahead of the robot's nose (1.48): in the
    first episode the robot walks into it (0.07 m at 1 m/s at most: not before the 2nd step; one contact begins)
    and is still pressing when the time limit ends the episode: 1 robot-obstacle collision and at least one step,
    0.05 s, of contact time.  The autoreset puts the team back at the start; standing still for the 15 steps of the
    second episode it touches nothing: 0 collisions of each kind and 0 s of contact, whatever the first counted."""
    from cabletow_env.batched import BatchedCableTowEnv

    near_wall = [box((1.75, 0.0), (0.4, 2.0))]
    env = BatchedCableTowEnv(env_fns=[lambda: placed_env(n=1, obstacles=near_wall, max_cycles=15)])
    env.reset(seed=0)
    episodes = []
    for a in [FWD] * 15 + [np.zeros(3, np.float32)] * 15:
        infos = env.step(a.astype(float)[None, None])[4]
        if "episode" in infos:
            episodes.append(infos["episode"][0])
    first, second = episodes
    assert first["collisions"] == 1 and first["collisions_by_kind"]["robot_obstacle"] == 1
    assert first["contact_time_s"] >= DT - 1e-12
    assert second["steps"] == 15 and second["collisions"] == 0
    assert second["collisions_by_kind"] == {"robot_obstacle": 0, "load_obstacle": 0, "robot_load": 0, "robot_robot": 0}
    assert second["contact_time_s"] == 0.0
