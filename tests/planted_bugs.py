"""Plant known bugs one at a time, run the tests that must catch them, and print which did.

    .venv/bin/python tests/planted_bugs.py            # every bug below, about a minute
    .venv/bin/python tests/planted_bugs.py NAME ...   # some of them

Each bug is an exact text replacement in one source file (it must match exactly once, so a refactor that
moves the code makes the script say so instead of silently testing nothing).  The file is restored after
each run, also on Ctrl-C.  The bugs are those of issue 15's table that the suite used to miss, with two
variants each for the switching penalty and the wall boxes, then the planner's geometry, the LiDAR's
line sharing, the shield's braking bound and the RLlib observation filter, then the expert's A*, duality,
mode and perception helpers, the baselines, the mode pool and the learned agents' data, selection and learning
curve; docs/testing.md records the outcome.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TESTS = ["tests/test_observation_table.py", "tests/test_reward.py", "tests/test_metrics_events.py",
         "tests/test_planner_checks.py", "tests/test_traction.py", "tests/test_geometry.py", "tests/test_lidar.py",
         "tests/test_shield.py", "tests/test_touching.py"]

BUGS = {
    "teammates observed in the world frame": (
        "cabletow_env/observation.py",
        "block[:, :, :m, 0] = c[..., None] * sx + s[..., None] * sy\n"
        "                block[:, :, :m, 1] = -s[..., None] * sx + c[..., None] * sy",
        "block[:, :, :m, 0] = sx\n                block[:, :, :m, 1] = sy"),
    "sign of the robot-frame rotation flipped": (
        "cabletow_env/observation.py",
        "rx = c[..., None] * vec[..., 0] + s[..., None] * vec[..., 1]\n"
        "        ry = c[..., None] * vec[..., 1] - s[..., None] * vec[..., 0]",
        "rx = c[..., None] * vec[..., 0] - s[..., None] * vec[..., 1]\n"
        "        ry = c[..., None] * vec[..., 1] + s[..., None] * vec[..., 0]"),
    "sign of the progress reward flipped": (
        "cabletow_env/stages.py",
        'rw["progress"] * (self.dist - dist)', 'rw["progress"] * (dist - self.dist)'),
    "load-obstacle contact callback removed": (
        "cabletow_env/physics.py",
        "        space.on_collision(CT_LOAD, CT_OBSTACLE, begin=self._begin_load_obstacle, separate=self._end_load_obstacle)\n",
        ""),
    "switching penalty 0 (config default)": (
        "baselines/central_config.py", "    switch_penalty: float = 0.5\n", "    switch_penalty: float = 0.0\n"),
    "switching penalty 0 (in the selection)": (
        "baselines/centralized.py",
        "sw = modes_mod.switch_cost(eff_mode, prev_mode) * cfg.switch_penalty",
        "sw = modes_mod.switch_cost(eff_mode, prev_mode) * 0.0"),
    "taut/slack hysteresis removed (taut_on only)": (
        "cabletow_env/stages.py",
        'taut = np.where(self.taut, self.length >= cab["slack_off"] * l0, self.length >= cab["taut_on"] * l0)',
        'taut = self.length >= cab["taut_on"] * l0'),
    "taut/slack hysteresis removed (slack_off only)": (
        "cabletow_env/stages.py",
        'taut = np.where(self.taut, self.length >= cab["slack_off"] * l0, self.length >= cab["taut_on"] * l0)',
        'taut = self.length >= cab["slack_off"] * l0'),
    "expert's wall box 3x thick (default)": (
        "baselines/expert.py",
        "def wall_boxes(bounds: tuple[float, float, float, float], thickness: float = 0.5)",
        "def wall_boxes(bounds: tuple[float, float, float, float], thickness: float = 1.5)"),
    "expert's wall box 3x thick (in the function)": (
        "baselines/expert.py", "    t = thickness\n", "    t = 3 * thickness\n"),
    "planner's traction without the f_min_fraction floor": (
        "baselines/central_nlp.py",
        "cap = rp.traction(spd) + rp.mass * cfg.u_extra_accel",
        "cap = rp.f_stall * (1.0 - spd / rp.v_free) + rp.mass * cfg.u_extra_accel"),
    "planner's attachment points not turned with the load": (
        "baselines/central_nlp.py",
        "c, s = R[0, 0], R[1, 0]  # the nodes of R", "c, s = 1.0, 0.0  # the nodes of R"),
    "planner's plan readout with the cable angle from the world x axis": (
        "baselines/central_nlp.py",
        "length, ang = cable_length_angle(d[..., 0], d[..., 1], th, self.alpha[None, :])",
        "length, ang = cable_length_angle(d[..., 0], d[..., 1], 0.0, 0.0)"),
    "LiDAR's opposite rays read the forward hits": (
        "cabletow_env/lidar.py",
        "if t <= zero and -t < bwd:\n                                bwd = -t",
        "if t >= zero and t < bwd:\n                                bwd = t"),
    "LiDAR rays see their own robot": (
        "cabletow_env/lidar.py",
        "                        if j >= s_static and not not_own[j - s_static, i]:\n"
        "                            continue  # a robot's rays ignore its own edges\n", ""),
    "LiDAR's hit test without the far end of the edge": (
        "cabletow_env/lidar.py", "if sp >= zero and sp <= one:", "if sp >= zero:"),
    "LiDAR's team corners turned the wrong way": (
        "cabletow_env/lidar.py", "bx[q] = x + c * lx[m, q] - s * ly[m, q]", "bx[q] = x + c * lx[m, q] + s * ly[m, q]"),
    "LiDAR ranges not clipped at the maximum range": (
        "cabletow_env/lidar.py", "out[b, i, k] = min(fwd, max_range)", "out[b, i, k] = fwd"),
    "LiDAR's batched scan reads world 0's edges for every world": (
        "cabletow_env/lidar.py", "ax[j], ay[j] = np.float32(sax[b, j]), np.float32(say[b, j])",
        "ax[j], ay[j] = np.float32(sax[0, j]), np.float32(say[0, j])"),
    "shield's closing speed with the sign flipped": (
        "agents/shield.py",
        "closing = np.asarray(velocity, dtype=float).reshape(-1, 2) @ geometry.dirs.T",
        "closing = -np.asarray(velocity, dtype=float).reshape(-1, 2) @ geometry.dirs.T"),
    "shield's braking without the policy period's latency": (
        "agents/shield.py", "+ np.asarray(speeds, dtype=float) * latency", "+ 0.0 * latency"),
    "shield's rotation rule with the slope's sign flipped": (
        "agents/shield.py", "np.column_stack([self.dirs, -own_extent_slope(", "np.column_stack([self.dirs, own_extent_slope("),
    "shield's activation distance doubled": (
        "agents/shield.py", "    active = gaps < activation\n", "    active = gaps < 2 * activation\n"),
    # the RLlib path's observation filter (run against tests/test_rllib_train.py only: RLLIB_TESTS)
    "RLlib policy acts on raw observations": (
        "agents/rllib_train.py", "            obs = normalize(obs, self._actor_filter)\n", "            obs = obs\n"),
    "RLlib filter recorded with the variance as its std": (
        "agents/rllib_filter.py", '"std": rs.std.astype(float).tolist()', '"std": rs.var.astype(float).tolist()'),
    "RLlib filter seeded with SB3's std as its variance": (
        "agents/rllib_filter.py", "np.asarray(var, dtype=np.float64) * max(", "np.sqrt(np.asarray(var, dtype=np.float64)) * max("),
    "RLlib policy without its recorded safety filter": (
        "agents/rllib_train.py", 'shield=meta.get("shield"))', "shield=None)"),
    "RLlib CTDE actor reads the last inputs (the global state)": (
        "agents/rllib_ctde.py", "batch[Columns.OBS][..., : self.actor_dim]", "batch[Columns.OBS][..., -self.actor_dim:]"),
    "RLlib copies all get runner 1's first index": (
        "agents/rllib_train.py", "return (max(int(worker), 1) - 1) * k + calls % k", "return (max(int(worker), 1) - 1) * k"),
    "env copies take the team size before the scene": (
        "agents/train.py", 'team_size_of_copy(cfg["env"]["team_sizes"], c, max(1, len(mix)))',
        'team_size_of_copy(cfg["env"]["team_sizes"], c, 1)'),
    # the per-robot shaping on the batched worlds (tests/test_train.py, tests/test_batched_training.py)
    "batched own_crossing paid by every robot of the world": (
        "agents/batched_training.py", "- self.own_crossing * core.crossing\n",
        "- self.own_crossing * core.crossing.any(axis=1, keepdims=True)\n"),
    "batched own_contact with the sign flipped": (
        "agents/batched_training.py", "- self.own_contact * out.collided", "+ self.own_contact * out.collided"),
    "per-robot rewards in world-major slots transposed": (
        "agents/vec_env.py", "r.astype(np.float32).reshape(-1)", "r.astype(np.float32).T.reshape(-1)"),
    "batched VecEnv marks every ending as a time-limit truncation": (
        "agents/vec_env.py", 'info["TimeLimit.truncated"] = bool(trunc[b] and not term[b])', 'info["TimeLimit.truncated"] = True'),
    "batched VecEnv never marks a time-limit truncation": (
        "agents/vec_env.py", 'info["TimeLimit.truncated"] = bool(trunc[b] and not term[b])', 'info["TimeLimit.truncated"] = False'),
    "batched VecEnv's terminal observation is the next episode's first": (
        "agents/vec_env.py", 'info["terminal_observation"] = infos["final_obs"][b, k]', 'info["terminal_observation"] = obs[b, k]'),
    "batched VecEnv carries the episode return into the next episode": (
        "agents/vec_env.py", "                self._ret[b] = 0.0\n", ""),
    "checkpoint ranking by the worst scene under the mean criterion": (
        "agents/checkpoint_select.py", 'return float(np.mean(succ)) if criterion == "mean" else float(min(succ))',
        "return float(min(succ))"),
    "checkpoint ranking breaks ties by more contacts first": (
        "agents/checkpoint_select.py", 'key=lambda r: (-r["score"], r["contacts_mean"],', 'key=lambda r: (-r["score"], -r["contacts_mean"],'),
    "checkpoint ranking breaks ties by the slower time to goal": (
        "agents/checkpoint_select.py", 'r["time_to_goal_mean_s"] if r["time_to_goal_mean_s"] is not None else float("inf")))',
        '-r["time_to_goal_mean_s"] if r["time_to_goal_mean_s"] is not None else float("inf")))'),
    "BC steps also move PPO's log standard deviation": (
        "agents/bc_regularizer.py", 'if name.startswith(("mlp_extractor.policy_net", "action_net"))]',
        'if name.startswith(("mlp_extractor.policy_net", "action_net", "log_std"))]'),
    "BC steps run while the actor is frozen": (
        "agents/bc_regularizer.py", "if not reg.steps or not all(p.requires_grad for p in self.params):",
        "if not reg.steps:"),
    "BC demonstrations reach the actor unnormalized": (
        "agents/bc_regularizer.py", 'if venv is not None and getattr(venv, "norm_obs", False):', "if False:"),
    "BC steps leave their gradients for PPO's step": (
        "agents/bc_regularizer.py", "                policy.zero_grad(set_to_none=True)  # log_std got a gradient too; PPO's step must not see it\n", ""),
    "joint-action env hands robot 0's action to every robot": (
        "cabletow_env/joint_action.py", "acts = {ag: a[3 * i: 3 * i + 3] for i, ag in enumerate(self._agents)}",
        "acts = {ag: a[0:3] for i, ag in enumerate(self._agents)}"),
    "joint-action env's observation in reverse robot order": (
        "cabletow_env/joint_action.py", "return np.concatenate([obs[a] for a in self._agents]).astype(np.float32)",
        "return np.concatenate([obs[a] for a in self._agents[::-1]]).astype(np.float32)"),
    "joint-action env reports termination as truncation": (
        "cabletow_env/joint_action.py", "bool(term[self._agents[0]]), \\\n            bool(trunc[self._agents[0]]), info",
        "bool(trunc[self._agents[0]]), \\\n            bool(term[self._agents[0]]), info"),
    # the expert's exact-friction escape (tests/test_expert.py)
    "exact escape at every stall, creep or not": (
        "baselines/expert.py", 'if creep or self.cfg["escape_exact_when"] == "stall":', "if True:"),
    "creep check sums the cable tensions instead of the force vectors": (
        "baselines/expert.py",
        "pull += tension[:, i, None] * d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-9)",
        "pull[:, 0] += tension[:, i]"),
    "exact planner built with the smooth model": (
        "baselines/expert.py", '**({"friction": "coulomb"} if exact else {})', "**{}"),
    "standstill measured from the last replan instead of the window's start": (
        "baselines/expert.py", "if float(np.hypot(*(hist[-1][1] - hist[0][1]))) < self.cfg[\"stall_planned\"]:",
        "if float(np.hypot(*(hist[-1][1] - hist[-2][1]))) < self.cfg[\"stall_planned\"]:"),
    # the decentralized planner's soft margins (tests/test_decentralized.py)
    "one slack per obstacle shared by every node": (
        "baselines/decentralized.py", "ecol = (k - 1) * P + j if n_eps > P else col", "ecol = col"),
    # the centralized solves' limits (tests/test_centralized.py): a count, not the machine's CPU clock
    "solves capped at 2 s of CPU time again": (
        "baselines/central_config.py", "    max_cpu_time: float = 30.0\n", "    max_cpu_time: float = 2.0\n"),
    "centralized planner's BLAS left on one thread per core": (
        "baselines/central_nlp.py", "        single_threaded_blas()  # an episode", "        (lambda: None)()  # an episode"),
    "decentralized planner's BLAS left on one thread per core": (
        "baselines/decentralized.py", "        single_threaded_blas()  # an episode", "        (lambda: None)()  # an episode"),
    "IPOPT's max_iter not taken from the config": (
        "baselines/central_nlp.py", '"max_iter": int(cfg.max_iter),', '"max_iter": 3000,'),
    # the cable-crossing input column and widening a checkpoint for it (tests/test_crossing_input.py)
    "crossing column of the batched worlds from the first robot's cable for all": (
        "agents/observation.py", "np.asarray(crossing, dtype=np.float32)[:, :, None]",
        "np.repeat(np.asarray(crossing, dtype=np.float32)[:, :1, None], crossing.shape[1], axis=1)"),
    "widened network's new column placed first": (
        "agents/train.py", "widen_state(src_state, src_actor), widen_normalize(norm, src_actor)",
        "widen_state(src_state, 0), widen_normalize(norm, 0)"),
    # the learned agents' inputs: the critic's global state, the waypoints' frame, the observation statistics
    "critic's global state with the robots relative to the goal, not the load": (
        "agents/ctde.py", "rows[:, :n, 0:2] = robots[:, :, :2] - load[:, None, :2]",
        "rows[:, :n, 0:2] = robots[:, :, :2] - goal[:, None, :]"),
    "critic's global state without the load's velocity": (
        "agents/ctde.py", "out[:, 2:7] = load[:, 2:7]", "out[:, 2:4] = load[:, 2:4]"),
    "critic's global state without the robots' velocities": (
        "agents/ctde.py", "rows[:, :n, 2:7] = robots[:, :, 2:7]", "rows[:, :n, 2:4] = robots[:, :, 2:4]"),
    "critic's global state without the elapsed fraction": (
        "agents/ctde.py", "out[:, -1] = s[:, -1]", "out[:, -1] = 0.0"),
    "waypoints' lateral coordinate with the rotation's sign flipped": (
        "agents/observation.py", "local[..., 1] = c * dy - sn * dx", "local[..., 1] = c * dy + sn * dx"),
    "deployed policy scales its inputs by the variance instead of the standard deviation": (
        "agents/ppo_policy.py",
        'self._std = np.sqrt(np.asarray(norm["var"], dtype=np.float64) + float(norm.get("epsilon", 1e-8)))',
        'self._std = np.asarray(norm["var"], dtype=np.float64) + float(norm.get("epsilon", 1e-8))'),
    "deployed policy plans its waypoints' path with the default margin, not the recorded one": (
        "agents/observation.py", 'path_margin=wp["path_margin"])', "path_margin=0.3)"),
    # contacts in progress and the per-step contact shaping (tests/test_touching.py)
    "a robot's contact with an obstacle or the load never ends in the counts": (
        "cabletow_env/physics.py", "            self.touch[1 + self._body_index[body]] -= 1\n", "            pass\n"),
    "contact time counted in the steps a contact begins, not while it lasts": (
        "cabletow_env/stages.py", "m.contact_time += self.touching.any(axis=1) * self.params.policy_dt",
        "m.contact_time += (np.array([len(e) for e in self._events]) > 0) * self.params.policy_dt"),
    "batched load_touching read from robot 0's flag": (
        "agents/batched_training.py", "- self.load_touching * core.touching[:, :1])",
        "- self.load_touching * core.touching[:, 1:2])"),
    "batched load_near from robot 0's clearance, not the load's": (
        "cabletow_env/stages.py", "out[b] = cl.items[b].body(self.state[b], 0)", "out[b] = cl.items[b].body(self.state[b], 1)"),
    "batched load clearance skips worlds whose bound is below the margin": (
        "cabletow_env/stages.py", "todo = np.flatnonzero(cl.has_obstacles & (bound < below))",
        "todo = np.flatnonzero(cl.has_obstacles & (bound >= below))"),
    "load_near measured against the default 0.3 m, not the path margin": (
        "agents/training_env.py", "near_cost(self._inner.unwrapped.load_clearance(), self._inner.features.path_margin)",
        "near_cost(self._inner.unwrapped.load_clearance(), 0.3)"),
    # the command and metrics stages (tests/test_metrics_events.py)
    "traction caps from the load's speed, not each robot's": (
        "cabletow_env/stages.py", "speeds = np.hypot(self.state[:, 1:, 3], self.state[:, 1:, 4])",
        "speeds = np.hypot(self.state[:, :1, 3], self.state[:, :1, 4]) + 0 * self.state[:, 1:, 3]"),
    "lateral command's world y without the heading's cosine": (
        "cabletow_env/stages.py", "vy = s * cmd[..., 0] + c * cmd[..., 1]", "vy = s * cmd[..., 0] + cmd[..., 1]"),
    "max tension from the first cable only": (
        "cabletow_env/stages.py", "m.max_tension[:] = np.fmax(m.max_tension, self.tension.max(axis=1))",
        "m.max_tension[:] = np.fmax(m.max_tension, self.tension[:, 0])"),
    # the random worlds' guarantees (tests/test_scenarios.py)
    "random obstacles kept only 0.3 m from the start's centre": (
        "cabletow_env/scenarios.py", "_clear_of(obs, spec.start[:2], 1.6 + 0.3)", "_clear_of(obs, spec.start[:2], 0.3)"),
    "random worlds' corridor without its configured margin": (
        "cabletow_env/scenarios.py", 'load_half + r["corridor_margin"])', "load_half)"),
    "random obstacles stretched up to twice their circle": (
        "cabletow_env/scenarios.py", "sq = rng.uniform(0.5, 1.0)", "sq = rng.uniform(0.5, 2.0)"),
    # the single-agent joint-action view (tests/test_env_api.py)
    "joint action read component by component instead of robot by robot": (
        "cabletow_env/joint_action.py", "acts = {ag: a[3 * i: 3 * i + 3] for i, ag in enumerate(self._agents)}",
        "acts = {ag: a[i::len(self._agents)] for i, ag in enumerate(self._agents)}"),
    # behaviour cloning (tests/test_imitation.py)
    "clone keeps its last epoch's network, not its best validation epoch's": (
        "agents/imitation.py", "    policy.load_state_dict(best[1])\n", "    pass\n"),
    "BC validation rows drawn row by row, not by whole episodes": (
        "agents/imitation.py", "val = _episode_split(episode if episode is not None else np.arange(len(x)), val_fraction, rng)",
        "val = _episode_split(np.arange(len(x)), val_fraction, rng)"),
    "BC without the floor on the log standard deviation": (
        "agents/imitation.py", "                    policy.log_std.clamp_(min=min_log_std)\n", "                    pass\n"),
    "BC inputs scaled by the variance instead of the standard deviation": (
        "agents/imitation.py", 'std = np.sqrt(np.asarray(normalize["var"], np.float64) + float(normalize["epsilon"]))',
        'std = np.asarray(normalize["var"], np.float64) + float(normalize["epsilon"])'),
    "DAgger's beta stays at one half in every round": (
        "agents/imitation.py", "else 0.5 ** k", "else 0.5"),
    "DAgger rounds reuse the first round's seeds": (
        "agents/imitation.py", "seed=seed + 1000 * k,", "seed=seed,"),
    "deployed policy ignores a fingerprint mismatch": (
        "agents/ppo_policy.py", "        if not allow_mismatch:\n            raise ValueError(", "        if False:\n            raise ValueError("),
    "deployed policy's observations not clipped after normalization": (
        "agents/ppo_policy.py", "obs = np.clip((obs - self._mean) / self._std, -self._clip, self._clip)",
        "obs = (obs - self._mean) / self._std"),
    "deployed policy's actions not clipped to [-1, 1]": (
        "agents/ppo_policy.py", "actions = np.clip(np.asarray(actions, dtype=np.float32), -1.0, 1.0)",
        "actions = np.asarray(actions, dtype=np.float32)"),
    "deployed policy samples with an unseeded generator": (
        "agents/ppo_policy.py", "self._rng = np.random.default_rng(seed)", "self._rng = np.random.default_rng()"),
    "deployed CTDE policy feeds the critic's part with ones": (
        "agents/ppo_policy.py", "np.zeros((len(obs), self.obs_dim - self.actor_dim), np.float32)",
        "np.ones((len(obs), self.obs_dim - self.actor_dim), np.float32)"),
    "batched worlds keep the last episode's smallest clearance after a reset": (
        "cabletow_env/metrics.py", "for f in _FLOAT_FIELDS + _INT_FIELDS + (",
        "for f in tuple(x for x in _FLOAT_FIELDS if x != \"min_clearance\") + _INT_FIELDS + ("),
    "metrics report the robot-obstacle events as all the events": (
        "cabletow_env/metrics.py", '"collisions": int(self.collisions[b].sum()),', '"collisions": int(self.collisions[b][0]),'),
    "metrics name the contact kinds in reverse order": (
        "cabletow_env/metrics.py", "zip(COLLISION_KINDS, self.collisions[b])", "zip(COLLISION_KINDS[::-1], self.collisions[b])"),
    "own_touching paid as a bonus": (
        "agents/training_env.py", 'r - (self.own_touching if infos.get(a, {}).get("touching")',
        'r + (self.own_touching if infos.get(a, {}).get("touching")'),
    # the expert's global A* planner (tests/test_global_planner.py, tests/test_path_margin.py)
    "A*'s world walls with the load's width and height swapped": (
        "baselines/global_planner.py",
        "ex = abs(math.cos(th)) * fw / 2 + abs(math.sin(th)) * fh / 2",
        "ex = abs(math.cos(th)) * fh / 2 + abs(math.sin(th)) * fw / 2"),
    "A*'s margin cells entered at the normal step cost": (
        "baselines/global_planner.py",
        "                    c *= mc\n",
        "                    c *= 1.0\n"),
    "path heading interpolated the long way round across pi": (
        "baselines/global_planner.py",
        "dth = float(wrap_angle(p[k + 1, 2] - p[k, 2]))",
        "dth = float(p[k + 1, 2] - p[k, 2])"),
    # the duality helpers (tests/test_duality.py) and the mode candidates (tests/test_modes.py)
    "polygon distance misses the first polygon inside the second": (
        "baselines/duality.py",
        "    if len(Q) >= 3 and _inside_convex(P[0], Q):\n        return 0.0\n",
        ""),
    "numpy transform_hform shifts the faces by -t": (
        "baselines/duality.py",
        "return Gw, np.asarray(g).ravel() + Gw @ np.asarray(t).ravel()",
        "return Gw, np.asarray(g).ravel() - Gw @ np.asarray(t).ravel()"),
    "mode budget without the guaranteed all-taut mode": (
        "baselines/modes.py",
        "    push((1,) * n)\n",
        ""),
    "failed solves ranked by metric before violation": (
        "baselines/modes.py",
        "key=lambda r: (r[\"violation\"], r[\"metric\"])",
        "key=lambda r: (r[\"metric\"], r[\"violation\"])"),
    # the expert's LiDAR perception (tests/test_perception.py) and the numpy actor (tests/test_numpy_actor.py)
    "perception's load filter never predicts (clock stamped before the time step)": (
        "baselines/perception.py",
        "        if self._last_time is not None:\n            self.kf.predict(t - self._last_time)\n        self._last_time = t",
        "        self._last_time = t\n        if self._last_time is not None:\n            self.kf.predict(t - self._last_time)"),
    "Kalman process noise with dt^2 for 1/2 dt^2": (
        "baselines/perception.py",
        "g[:3] = 0.5 * dt**2 * np.eye(3)",
        "g[:3] = dt**2 * np.eye(3)"),
    "perceived boxes around the voxel centres, not the whole voxels": (
        "baselines/perception.py",
        "bounding_box(c, self.box_padding + 0.5 * self.voxel)",
        "bounding_box(c, self.box_padding)"),
    "hits at the left wall kept (wall margin outside the bounds)": (
        "baselines/perception.py",
        "(pts[:, 0] > xmin + m)",
        "(pts[:, 0] > xmin - m)"),
    "numpy actor's LeakyReLU with the default slope, not the layer's": (
        "agents/numpy_actor.py",
        "slope = float(module.negative_slope)",
        "slope = 0.01"),
    "numpy actor's ELU with alpha 1, not the layer's": (
        "agents/numpy_actor.py",
        "alpha = float(module.alpha)",
        "alpha = 1.0"),
    # the learned agents' data and selection (tests/test_dataset.py, test_checkpoint_select.py, test_bc_regularizer.py, test_refeature.py)
    "collection's unit keys without the sweep's tag": (
        "agents/collect.py",
        "+ (f\"|{tag}\" if tag else \"\")",
        ""),
    "recorded actions not clipped to the action box": (
        "agents/collect.py",
        "a = np.stack([np.clip(np.asarray(actions[ag], np.float64), -1.0, 1.0) for ag in agents])",
        "a = np.stack([np.asarray(actions[ag], np.float64) for ag in agents])"),
    "checkpoint selection runs every episode on the first validation seed": (
        "agents/checkpoint_select.py",
        "EpisodeTask(c, sc, seed + k, n_robots, load)",
        "EpisodeTask(c, sc, seed, n_robots, load)"),
    "BC regularizer trains on failed demonstrations too": (
        "agents/bc_regularizer.py",
        "with_waypoints=True, successful_only=True, waypoints=waypoints",
        "with_waypoints=True, successful_only=False, waypoints=waypoints"),
    "re-featured body states read their velocities one column early": (
        "agents/refeature.py",
        "rows[..., 4:7]",
        "rows[..., 3:6]"),
    # the mode pool's deadlines and warm starts (tests/test_pool_faults.py) and the scripted tow (tests/test_scripted.py)
    "pool deadline from the batch start for every task, whatever its place in the queue": (
        "baselines/parallel.py",
        "deadline = min(t0 + per_task * (i // self.workers + 1), batch_end)",
        "deadline = min(t0 + per_task, batch_end)"),
    "warm start requested without duals passes None duals to the solver": (
        "baselines/parallel.py",
        "warm = task.warm and task.lam_x0 is not None and task.lam_g0 is not None",
        "warm = task.warm"),
    "scripted tow's world-to-robot rotation with the sign flipped": (
        "baselines/scripted.py",
        "v_robot = np.array([c * v_world[0] + s * v_world[1], -s * v_world[0] + c * v_world[1]])",
        "v_robot = np.array([c * v_world[0] - s * v_world[1], s * v_world[0] + c * v_world[1]])"),
    "scripted tow fanned toward the other side": (
        "baselines/scripted.py",
        "d = heading + self.fan * np.clip(side, -1.0, 1.0)",
        "d = heading - self.fan * np.clip(side, -1.0, 1.0)"),
    "scripted tow slows its turn near the goal too": (
        "baselines/scripted.py",
        "cmd[:2] *= speed_scale",
        "cmd *= speed_scale"),
    # the path cache's key, the CasADi faces and the random baseline's seed
    "A*'s cached path served for a new goal": (
        "baselines/global_planner.py",
        "path_key = (grid_key, tuple(goal))",
        "path_key = grid_key"),
    "CasADi hform_from_vertices with inward normals": (
        "baselines/duality.py",
        "            n = ca.horzcat(e[1], -e[0])",
        "            n = ca.horzcat(-e[1], e[0])"),
    "random baseline not seeded at reset": (
        "baselines/scripted.py",
        "self.rng = np.random.default_rng(seed)",
        "self.rng = np.random.default_rng()"),
    # the transitions' width check (tests/test_dataset.py)
    "transitions refused only when narrower than the policy's input": (
        "agents/dataset.py",
        "if expected_obs_dim is not None and D != expected_obs_dim:",
        "if expected_obs_dim is not None and D < expected_obs_dim:"),
    "transitions' returns not discounted": (
        "agents/dataset.py", 'acc = rew[t] + 0.99 * acc * (not ep["terminations"][t])',
        'acc = rew[t] + acc * (not ep["terminations"][t])'),
    "transitions pair each action with the next observation": (
        "agents/dataset.py", 'o = ep["observations"][:-1]  # [T, n, D]', 'o = ep["observations"][1:]  # [T, n, D]'),
    "transitions pair each step with the next step's waypoints": (
        "agents/dataset.py", "o = np.concatenate([o, wp[:-1]], axis=2)", "o = np.concatenate([o, wp[1:]], axis=2)"),
    "transitions keep failed demonstrations when asked for successful ones": (
        "agents/dataset.py", "if successful_only and not use_labels and not ep.attrs", "if False and not use_labels and not ep.attrs"),
    "transitions ignore the expert labels under labels='auto'": (
        "agents/dataset.py", 'use_labels = labels == "expert" or (labels == "auto" and "expert_actions" in ep)',
        'use_labels = labels == "expert"'),
    "episode check accepts arrays with extra rows": (
        "agents/dataset.py", "if g[a].shape[0] != T + extra:", "if g[a].shape[0] < T + extra:"),
    # the learning curve's drawing (tests/test_learning_curve_cli.py)
    "learning curve drawn in the order the points were given": (
        "agents/learning_curve.py",
        "    pts = sorted(points, key=lambda p: p[\"env_steps\"])",
        "    pts = list(points)"),
    "learning curve's contacts averaged over the episodes with a contact only": (
        "agents/learning_curve.py", 'v = [float(e["collisions"]) for e in eps]',
        'v = [float(e["collisions"]) for e in eps if e["collisions"]]'),
    # the core env's modules: summaries, seeding, snapshots, config merging, batched infos, content checks
    "summary's contact time averaged over the episodes with contact only": (
        "cabletow_env/evaluation.py", '"contact_time_mean_s": _mean(r.get("contact_time_s") for r in rows),',
        '"contact_time_mean_s": _mean(r.get("contact_time_s") for r in rows if r.get("contact_time_s")),'),
    "evaluate with a policy object plays the first seed in every episode": (
        "cabletow_env/evaluation.py", "rows.append(run_episode(env, pol, seed + k).metrics)",
        "rows.append(run_episode(env, pol, seed).metrics)"),
    "team clearance ranks the obstacles by the bounds of the team's earlier place": (
        "cabletow_env/geometry.py",
        "if last is not None and last[0].shape == centres.shape and np.array_equal(last[0], centres):",
        "if last is not None and last[0].shape == centres.shape:"),
    "reset seeds every robot's action space with the same seed": (
        "cabletow_env/env.py", "self.action_spaces[a].seed(seed + i)", "self.action_spaces[a].seed(seed)"),
    "a zero traction floor (f_min_fraction = 0) refused": (
        "cabletow_env/env.py", 'if k in ("mu_tan", "mu_tor", "f_min_fraction"):', 'if k in ("mu_tan", "mu_tor"):'),
    "snapshot's time counted in physics substeps": (
        "cabletow_env/env.py", "time=self._steps * self.params.policy_dt", "time=self._steps * self.params.physics_dt"),
    "LiDAR points include the rays that hit nothing (at the range)": (
        "cabletow_env/env.py", "return [h[rng < r - 1e-9] for h, rng in zip(hits, self._lidar_ranges)]",
        "return [h for h, rng in zip(hits, self._lidar_ranges)]"),
    "snapshot's robot corners with length and width swapped": (
        "cabletow_env/snapshot.py", "box_polygon(r.x, r.y, r.theta, rp.length, rp.width)",
        "box_polygon(r.x, r.y, r.theta, rp.width, rp.length)"),
    "snapshot's load corners with width and height swapped": (
        "cabletow_env/snapshot.py", "box_polygon(b.x, b.y, b.theta, lp.width, lp.height)",
        "box_polygon(b.x, b.y, b.theta, lp.height, lp.width)"),
    "user load presets replace the shipped ones": (
        "cabletow_env/config.py", "            merged = copy.deepcopy(dict(default))\n", "            merged = {}\n"),
    "batched touching info read one body early (robot 0 gets the load's flag)": (
        "cabletow_env/batched.py", '"touching": c.touching[:, 1:].copy()', '"touching": c.touching[:, :-1].copy()'),
    "centralized vector env reads its actions component by component": (
        "cabletow_env/batched.py", "self.batch.step(a.reshape(self.num_envs, self.batch.n, 3))",
        "self.batch.step(a.reshape(self.num_envs, 3, self.batch.n).transpose(0, 2, 1))"),
    "batched worlds with different attachment points accepted": (
        "cabletow_env/batched.py",
        'for name in ("robot", "attachments", "policy_dt", "substeps", "solver_iterations"):',
        'for name in ("robot", "policy_dt", "substeps", "solver_iterations"):'),
    "batched worlds with different reward weights accepted": (
        "cabletow_env/batched.py", '_SAME_SECTIONS = ("cables", "reward", "termination", "lidar", "observation")',
        '_SAME_SECTIONS = ("cables", "termination", "lidar", "observation")'),
    "batched world's collision counts carried into its next episode": (
        "cabletow_env/metrics.py", '("success", "time_to_goal", "end_reason", "collisions")',
        '("success", "time_to_goal", "end_reason")'),
    "attachment on a face's line beyond the load's corner accepted": (
        "cabletow_env/env.py",
        "if abs(abs(x) - lp.width / 2) > 1e-6 and abs(abs(y) - lp.height / 2) > 1e-6 or \\\n"
        "                    abs(x) > lp.width / 2 + 1e-6 or abs(y) > lp.height / 2 + 1e-6:",
        "if abs(abs(x) - lp.width / 2) > 1e-6 and abs(abs(y) - lp.height / 2) > 1e-6:"),
    "integer setting given a fraction cut silently": (
        "cabletow_env/config.py",
        "        if isinstance(default, int) and not isinstance(default, bool) and isinstance(value, float) "
        "and not value.is_integer():\n"
        '            raise ConfigError(f"{where}: expected an integer, got {value!r}")\n', ""),
    "content check with half the load's long side instead of its short side": (
        "cabletow_env/feasibility.py", "r = 0.5 * min(lp.width, lp.height)  # the load",
        "r = 0.5 * max(lp.width, lp.height)  # the load"),
    "team extent with the robots at the smallest cable fraction": (
        "cabletow_env/feasibility.py", 'params.cable.length, sn["cable"][1]):', 'params.cable.length, sn["cable"][0]):'),
    "installed policies win over the ones registered in-process": (
        "cabletow_env/policy.py", "    found: dict[str, Any] = dict(entry_points(POLICY_GROUP))\n    found.update(_LOCAL)\n",
        "    found: dict[str, Any] = dict(_LOCAL)\n    found.update(entry_points(POLICY_GROUP))\n"),
    "load's moment of inertia doubled (/6 for /12)": (
        "cabletow_env/params.py", "return self.mass * (self.width**2 + self.height**2) / 12.0",
        "return self.mass * (self.width**2 + self.height**2) / 6.0"),
    "robots' moment of inertia doubled (/6 for /12)": (
        "cabletow_env/params.py", "return self.mass * (self.length**2 + self.width**2) / 12.0",
        "return self.mass * (self.length**2 + self.width**2) / 6.0"),
    "recorder without infos reads the tension without its 200 N scale": (
        "agents/collect.py", "if infos else cab[:, 2] * 200.0", "if infos else cab[:, 2]"),
    "recorder without infos reads the cables one state entry early": (
        "agents/collect.py", "cab = state[7 + 7 * n: 7 + 11 * n]", "cab = state[6 + 7 * n: 6 + 11 * n]"),
    # cabletow report, the shield's settings and bookkeeping, the LiDAR's near-edge cache
    "report check passes when only an earlier page drifted": (
        "cabletow_env/report.py", "status = max(status, _page(Path(page), args))", "status = _page(Path(page), args)"),
    "report check exits 0 on a drifted table": (
        "cabletow_env/report.py", "            return 1\n        print(f\"{path}: every",
        "            return 0\n        print(f\"{path}: every"),
    "report run goes on after a failing job": (
        "cabletow_env/report.py", "                return rc\n", ""),
    "shield accepts an activation equal to the margin": (
        "agents/shield.py", "activation <= margin:", "activation < margin:"),
    "shield's filtered rate carried into the next episode": (
        "agents/shield.py", "        self.shield.steps = self.shield.filtered = self.shield.detoured = 0\n", ""),
    "shield's braking reach without the margin": (
        "agents/shield.py", "float(margin + np.interp(fastest", "float(np.interp(fastest"),
    "shield's command box clips the lateral speed at the sagittal limit": (
        "agents/shield.py", "min(max(y, -by), by)", "min(max(y, -bx), bx)"),
    # the compiled loops' cache fallback (tests/test_jit.py)
    "compiled loops fail where numba cannot keep a cache": (
        "cabletow_env/jit.py", "            return numba.njit(**options)(fn)\n", "            raise\n"),
    # the convex hull's sort (tests/test_geometry.py)
    "convex hull's points sorted by y first": (
        "cabletow_env/geometry.py", "pts = pts[np.lexsort((pts[:, 1], pts[:, 0]))]", "pts = pts[np.lexsort((pts[:, 0], pts[:, 1]))]"),
    "convex hull keeps repeated points": (
        "cabletow_env/geometry.py", "pts = pts[np.concatenate(([True], (pts[1:] != pts[:-1]).any(axis=1)))]",
        "pts = pts[np.concatenate(([True], np.ones(len(pts) - 1, dtype=bool)))]"),
    # the clearance metric's compiled search (cabletow_env.geometry._boxes_kernel, tests/test_clearance.py)
    "clearance without the obstacle vertices to the team's edges": (
        "cabletow_env/geometry.py", "                d2 = point_segment_d2(vx[lo:hi], vy[lo:hi], x, y, ex, ey, 0, x.shape[0], d2)\n",
        ""),
    "clearance stops after the first k obstacles by bound": (
        "cabletow_env/geometry.py", "if upto >= n_obs or best <= bound[order[upto]]:", "if True:"),
    "clearance corners rotated with the lateral offset's sign flipped": (
        "cabletow_env/geometry.py", "x[4 * b + q] = sx[b] + c[b] * lx[b, q] - s[b] * ly[b, q]",
        "x[4 * b + q] = sx[b] + c[b] * lx[b, q] + s[b] * ly[b, q]"),
    # the global planner's cell lookup and compiled Dijkstra (tests/test_global_planner.py)
    "planner's cell lookup clamps y with the x size": (
        "baselines/global_planner.py", "return min(max(i, 0), nx - 1), min(max(j, 0), ny - 1)",
        "return min(max(i, 0), nx - 1), min(max(j, 0), nx - 1)"),
    "planner's Dijkstra charges the weight of the cell farther from the goal": (
        "baselines/global_planner.py", "d2 = d + steps[s, 2] * wij", "d2 = d + steps[s, 2] * weight[i2, j2]"),
    # the compiled projection loop (agents.shield._kernel)
    "shield projection without the division by the row's squared norm": (
        "agents/shield.py", "excess = (x * dx + y * dy + w * dw - bound[i, j]) / d2[j]",
        "excess = x * dx + y * dy + w * dw - bound[i, j]"),
    "shield projection stops after its first sweep": (
        "agents/shield.py", "                if not moved:\n                    break\n",
        "                break\n"),
    "shield projection leaves the yaw rate unwritten": (
        "agents/shield.py", "            if not planar:\n                out[i, 2] = w\n", ""),
    "shield changed-row test without its absolute tolerance": (
        "agents/shield.py", "np.abs(w - v) <= 1e-9 + 1e-5 * np.abs(v)", "np.abs(w - v) <= 1e-5 * np.abs(v)"),
    "shield reads the own velocity with vx and vy swapped": (
        "agents/shield.py", 'self.velocity = [raw.layout.index("vx"), raw.layout.index("vy")]',
        'self.velocity = [raw.layout.index("vy"), raw.layout.index("vx")]'),
    "LiDAR's near edges gathered without the reuse margin": (
        "cabletow_env/lidar.py", "near = self._gather(xy, self.max_range + self.REUSE_MARGIN)",
        "near = self._gather(xy, self.max_range)"),
    "LiDAR's near edges reused however far the team moved": (
        "cabletow_env/lidar.py",
        "if cached is not None and cached[0].shape == xy.shape and np.abs(xy - cached[0]).max() <= self.REUSE_MARGIN:",
        "if cached is not None:"),
    "LiDAR hit points ignore the robot's heading": (
        "cabletow_env/lidar.py", "ang = state[1:, 2:3] + self.offsets[None, :]",
        "ang = self.offsets[None, :] + 0 * state[1:, 2:3]"),
    # the evaluation backends, the RLlib env creators, the renderer, the training env
    "run_local shares an env across tasks with other env settings": (
        "cabletow_env/backends.py", "                 repr(sorted(t.env_kwargs.items())), t.cpus)", "                 t.cpus)"),
    "failed episode recorded under the policy's argument, not its name": (
        "cabletow_env/backends.py", '"policy": task.policy.split(":")[0] if', '"policy": task.policy.split(":")[-1] if'),
    "Ray address with port 65536 accepted": (
        "cabletow_env/backends.py", "not 0 < int(port) < 65536", "not 0 < int(port) <= 65536"),
    "connect overrides the user's RAY_worker_niceness": (
        "cabletow_env/backends.py", 'os.environ.setdefault("RAY_worker_niceness", "0")',
        'os.environ["RAY_worker_niceness"] = "0"'),
    "connect ignores RAY_ADDRESS": (
        "cabletow_env/backends.py", 'address = os.environ.get("RAY_ADDRESS", "")', 'address = ""'),
    "connect claims a Ray it joined already connected as its own": (
        "cabletow_env/backends.py", "    if ray.is_initialized():\n        return False",
        "    if ray.is_initialized():\n        return True"),
    "RLlib env_creator drops its env config": (
        "cabletow_env/rllib.py", "return ParallelPettingZooEnv(parallel_env_creator(config))",
        "return ParallelPettingZooEnv(parallel_env_creator(None))"),
    "env config checks only its first key": (
        "cabletow_env/rllib.py", "    kw = dict(config)\n    for key in kw:", "    kw = dict(config)\n    for key in list(kw)[:1]:"),
    "slack cable crossing an obstacle not drawn red": (
        "cabletow_env/render.py", "colour = CROSSING_CABLE if cab.crosses_obstacle else SLACK_CABLE", "colour = SLACK_CABLE"),
    "taut cable crossing an obstacle not drawn red": (
        "cabletow_env/render.py", "colour = CROSSING_CABLE if cab.crosses_obstacle else TAUT_CABLE", "colour = TAUT_CABLE"),
    "slack cable sag not capped at half the chord": (
        "cabletow_env/render.py", "h = min(math.sqrt(3.0 * c * (cable_length - c) / 8.0), 0.5 * c)",
        "h = math.sqrt(3.0 * c * (cable_length - c) / 8.0)"),
    "goal tolerance circle drawn at the nominal 60 px/m": (
        "cabletow_env/render.py", "tol_px = max(2, int(round(snap.goal_tolerance * self.scale)))",
        "tol_px = max(2, int(round(snap.goal_tolerance * 60)))"),
    "randomized load mass set on the old scenario's preset after a switch": (
        "agents/training_env.py", "            preset = load_scenario_spec(self._pending_scenario).load\n", "            pass\n"),
    "training shield judges the unclipped action": (
        "agents/training_env.py", "np.clip(np.asarray(a, dtype=float), -1.0, 1.0) if k in self._last_obs",
        "np.asarray(a, dtype=float) if k in self._last_obs"),
    # the training config's range checks (agents/train.py), the checkpoint copy command, more of the training env
    "train.total_timesteps = 0 accepted": (
        "agents/train.py", '>= (0 if key == "eval_every" else 1),',
        '>= 0,'),
    "randomized range starting at 0 accepted": (
        "agents/train.py", '0 < rng[0] <= rng[1])),',
        '0 <= rng[0] <= rng[1])),'),
    "randomized range with low = high refused": (
        "agents/train.py", '0 < rng[0] <= rng[1])),',
        '0 < rng[0] < rng[1])),'),
    "observation.waypoints = 0 accepted": (
        "agents/train.py", 'need(o["waypoints"] >= 1,',
        'need(o["waypoints"] >= 0,'),
    "ppo.n_steps = 1 accepted": (
        "agents/train.py", 'need(p["n_steps"] >= 2,',
        'need(p["n_steps"] >= 1,'),
    "train.eval_episodes = 0 accepted": (
        "agents/train.py", 'need(t["eval_episodes"] >= 1,',
        'need(t["eval_episodes"] >= 0,'),
    "env.mix with as many scenes as copies refused": (
        "agents/train.py", 'need(len(mix) <= t["n_copies"], f"env.mix has',
        'need(len(mix) < t["n_copies"], f"env.mix has'),
    "negative train.critic_warmup accepted": (
        "agents/train.py", 'need(isinstance(t["critic_warmup"], int) and t["critic_warmup"] >= 0,',
        'need(isinstance(t["critic_warmup"], int),'),
    "observation.path_margin = 0 refused": (
        "agents/train.py", 'need(o["path_margin"] >= 0,',
        'need(o["path_margin"] > 0,'),
    "empty ppo.net_arch accepted": (
        "agents/train.py", 'need(isinstance(p["net_arch"], list) and p["net_arch"] and all(',
        'need(isinstance(p["net_arch"], list) and all('),
    "curriculum stage without a scenario accepted": (
        "agents/train.py", '        need(isinstance(st, Mapping) and "scenario" in st,',
        '        need(isinstance(st, Mapping),'),
    # the physics/observation fingerprint of checkpoints and datasets (tests/test_fingerprint.py)
    "fingerprint leaves out the cables' taut/slack thresholds": (
        "cabletow_env/fingerprint.py",
        '        "cables": {"taut_on": float(cfg["cables"]["taut_on"]), "slack_off": float(cfg["cables"]["slack_off"])},\n', ""),
    "fingerprint leaves out the load's friction": (
        "cabletow_env/fingerprint.py", 'for k in ("width", "height", "mu_tan", "mu_tor")}', 'for k in ("width", "height")}'),
    "fingerprint leaves out the LiDAR's range": (
        "cabletow_env/fingerprint.py", '"lidar_range": float(cfg["lidar"]["range"]),\n', "\n"),
    "fingerprint diff names only the first differing rule": (
        "cabletow_env/fingerprint.py", "        if va == vb:\n            continue", "        if va == vb or lines:\n            continue"),
    "fingerprint diff names the first equal index of a list": (
        "cabletow_env/fingerprint.py", "enumerate(zip(va, vb)) if x != y)", "enumerate(zip(va, vb)) if x == y)"),
    "fingerprint diff misses a rule present on one side only": (
        "cabletow_env/fingerprint.py", "for key in sorted(set(a) | set(b)):", "for key in sorted(set(a) & set(b)):"),
    "with_waypoints copies without the new replan distance": (
        "agents/with_waypoints.py", 'new["replan_distance"] = check_replan_distance(replan_distance)',
        "check_replan_distance(replan_distance)"),
    "global planner keeps its path however far the load is from it": (
        "baselines/global_planner.py", "if _distance_to_path(self._path, start[:2]) <= self.replan_distance:",
        "if _distance_to_path(self._path, start[:2]) <= max(self.replan_distance, 1.0):"),
    "with_waypoints command copies DST onto SRC": (
        "agents/with_waypoints.py", "print(copy_with_waypoints(a.src, a.dst, a.path_margin, a.replan_distance))",
        "print(copy_with_waypoints(a.dst, a.src, a.path_margin, a.replan_distance))"),
    "CTDE training space with the global state's lower bound +100": (
        "agents/training_env.py", "np.concatenate([space.low, -big])", "np.concatenate([space.low, big])"),
    "near cost without its floor at 0 (a bonus beyond the margin)": (
        "agents/training_env.py", "return np.maximum(0.0, 1.0 - np.asarray(d, dtype=float) / float(margin))",
        "return 1.0 - np.asarray(d, dtype=float) / float(margin)"),
    "shield filters agents that have an observation but no action": (
        "agents/shield.py", "agents = [k for k in actions if k in observations]", "agents = [k for k in observations]"),
    "report tables of jobs with a dot in their name left unfilled": (
        "cabletow_env/report.py", r"(?P<name>[\w.-]+)", r"(?P<name>[\w-]+)"),
    "results.yaml with no jobs accepted": (
        "cabletow_env/report.py", "    if not isinstance(jobs, dict) or not jobs:", "    if not isinstance(jobs, dict):"),
    "results.yaml job given as a list, not a command line, accepted": (
        "cabletow_env/report.py", "        if not isinstance(cmd, str) or not cmd.split():", "        if not cmd:"),
    "report run with an unknown job name not refused": (
        "cabletow_env/report.py", '    if unknown:\n        print(f"error: unknown job(s)',
        '    if False:\n        print(f"error: unknown job(s)'),
    "report check of a missing page exits 0": (
        "cabletow_env/report.py", '        print(f"error: no page {path}", file=sys.stderr)\n        return 2',
        '        print(f"error: no page {path}", file=sys.stderr)\n        return 0'),
    "robot colours stick at the last one after the twelfth robot": (
        "cabletow_env/render.py", "return ROBOT_COLOURS[i % len(ROBOT_COLOURS)]",
        "return ROBOT_COLOURS[min(i, len(ROBOT_COLOURS) - 1)]"),
    "heading triangle drawn at the robot's back": (
        "cabletow_env/render.py",
        "            tip = r.position + fwd * (0.45 * rp.length)\n            base = r.position + fwd * (0.2 * rp.length)",
        "            tip = r.position - fwd * (0.45 * rp.length)\n            base = r.position - fwd * (0.2 * rp.length)"),
    "vertical grid lines at whole metres of the image, not the world": (
        "cabletow_env/render.py", "            c = int(math.floor((gx - xmin) * self.scale))",
        "            c = int(math.floor(gx * self.scale))"),
    "horizontal grid lines counted from the bottom of the image": (
        "cabletow_env/render.py", "            r = int(math.floor((ymax - gy) * self.scale))",
        "            r = int(math.floor((gy - ymin) * self.scale))"),
    "goal disc a fixed 3 px whatever the scale": (
        "cabletow_env/render.py",
        "pg.draw.circle(surf, GOAL, (float(gc[0]), float(gc[1])), max(3, GOAL_MARKER_M * self.scale))",
        "pg.draw.circle(surf, GOAL, (float(gc[0]), float(gc[1])), 3)"),
    "render bounds of zero width or height accepted": (
        "cabletow_env/render.py", "and xmax > xmin and ymax > ymin):", "and xmax >= xmin and ymax >= ymin):"),
    "render size cap below 16 px accepted": (
        "cabletow_env/render.py", "max_size >= 16):", "max_size >= 1):"),
    "report drops a table block whose JSON is missing": (
        "cabletow_env/report.py", "            return m.group(0)\n", '            return ""\n'),
    "report table from a JSON's stored summary instead of its episodes": (
        "cabletow_env/report.py", 'return markdown_table([summarize(r["episodes"]) for r in runs])',
        'return markdown_table([r["summary"] if "summary" in r else summarize(r["episodes"]) for r in runs])'),
    "report table of an empty runs list accepted": (
        "cabletow_env/report.py", "    if not isinstance(runs, list) or not runs:", "    if not isinstance(runs, list):"),
    # the detour rule of the safety filter (agents/detour.py)
    "detour: a surface near the attachment end blocks": (
        "agents/detour.py", "if cut > 0 and cut < d - SHORT:", "if cut > 0 and cut < d:"),
    "detour: hits on one side of the cable line block": (
        "agents/detour.py", "side[a] * side[b] <= 0 and side[a] != side[b]", "abs(side[a]) < 0.4"),
    "detour: hits on the load's own box block": (
        "agents/detour.py", " < SURFACE_GAP or other[a] or other[b]:", " < SURFACE_GAP:"),
    "detour: teammates' hits block": (
        "agents/detour.py", "                        other[k] = True\n", "                        pass\n"),
    "detour: the load's box in the robot's frame unrotated": (
        "agents/detour.py", "abs(c * qx + s * qy) <= load_x and abs(-s * qx + c * qy) <= load_y",
        "abs(qx) <= load_x and abs(qy) <= load_y"),
    "detour: the rays looked at miss the cable's direction": (
        "agents/detour.py", "ray = (j0 - 1 + k) % rays", "ray = (j0 + 1 + k) % rays"),
    "detour: batched training worlds drop the rule": (
        "agents/batched_training.py", "self.shield = Shield(**first.shield.settings)",
        "self.shield = Shield(**{**first.shield.settings, \"detour\": False})"),
    "detour: clockwise searched first": (
        "agents/detour.py", "        for sign in (1, -1):\n", "        for sign in (-1, 1):\n"),
    "detour: walks along the first clear ray, not one beyond": (
        "agents/detour.py", "return (j0 + sign * (k + 1)) % rays", "return (j0 + sign * k) % rays"),
    "detour: speed the faster axis limit": (
        "agents/detour.py", "self.speed = float(np.min(self.scale))", "self.speed = float(np.max(self.scale))"),
    "detour: setting ignored by the filter": (
        "agents/shield.py", "        if self.settings[\"detour\"]:\n            from .detour import detour_actions",
        "        if False:\n            from .detour import detour_actions"),
    "detour: detour:SPEC drops a checkpoint's recorded filter": (
        "agents/shield.py", "settings = {**own.settings, **filt, \"detour\": True}",
        "settings = {**DEFAULTS, **filt, \"detour\": True}"),
    "nlp jit: CABLETOW_NLP_JIT=0 ignored": (
        "baselines/nlp_compile.py", 'return bool(requested) and flag not in ("0", "false", "off", "no")',
        "return bool(requested)"),
    "nlp jit: library keyed on the solver's name only": (
        "baselines/nlp_compile.py", 'lib = out_dir / f"{name}_{key[:32]}.so"', 'lib = out_dir / f"{name}.so"'),
    "nlp jit: compiler flags left out of the key": (
        "baselines/nlp_compile.py", 'key = hashlib.sha256(code + "\\0".join([*cmd[1:], ca.__version__',
        'key = hashlib.sha256(code + "\\0".join([ca.__version__'),
    "nlp jit: a cached library compiled again": (
        "baselines/nlp_compile.py", "                if lib.exists() and not rebuild:\n                    return lib\n", ""),
    "nlp jit: a failing compiler raises": (
        "baselines/nlp_compile.py", "except (OSError, subprocess.SubprocessError) as err:", "except OSError as err:"),
    "nlp jit: the .ref file keyed without the expressions": (
        "baselines/nlp_compile.py", 'key = hashlib.sha256((graph + "\\0" + meta).encode()).hexdigest()',
        'key = hashlib.sha256(meta.encode()).hexdigest()'),
    "nlp jit: no .ref file written": (
        "baselines/nlp_compile.py", "        _remember(ref, lib)\n", ""),
    "decentralized: moving slots moved the wrong way": (
        "baselines/decentralized.py", "V = V + ca.repmat((k * dt * VEL[:, j]).T, K, 1)",
        "V = V - ca.repmat((k * dt * VEL[:, j]).T, K, 1)"),
    "decentralized: velocities in the given order, not the slots'": (
        "baselines/decentralized.py", "vel[cfg.n_obstacles + 1 + k] = robot_velocities[i]",
        "vel[cfg.n_obstacles + 1 + k] = robot_velocities[k]"),
    "decentralized: signed distance left a norm bound": (
        "baselines/duality.py", "(ca.sumsqr(At_lam) - 1.0, 0.0 if signed else -ca.inf, 0.0),",
        "(ca.sumsqr(At_lam) - 1.0, -ca.inf, 0.0),"),
    "decentralized: signed distance's cold duals sum to zero": (
        "baselines/decentralized.py", "L[j] = [max(a1, 0.0), max(a2, 0.0), max(-a1, 0.0), max(-a2, 0.0)]",
        "L[j] = 0.5"),
    "decentralized: expert passes swept boxes to moving slots": (
        "baselines/expert.py", "sweep = 0.0 if self.dec_cfg.moving_slots else horizon", "sweep = horizon"),
    "decentralized: slack per margin inverted": (
        "baselines/decentralized.py", "scale = np.tile(cfg.robot_distance / dj, n_eps // P)",
        "scale = np.tile(dj / cfg.robot_distance, n_eps // P)"),
    "decentralized: slack per margin with the slots shifted by one": (
        "baselines/decentralized.py", "scale = np.tile(cfg.robot_distance / dj, n_eps // P)",
        "scale = np.tile(np.roll(cfg.robot_distance / dj, 1), n_eps // P)"),
    "decentralized: traction envelope at the speed of the first node for all": (
        "baselines/decentralized.py", "speed = ca.sqrt(X[3, k] ** 2 + X[4, k] ** 2 + 1e-4) - 1e-2",
        "speed = ca.sqrt(X[3, 0] ** 2 + X[4, 0] ** 2 + 1e-4) - 1e-2"),
    "decentralized: traction envelope without the robot's mass": (
        "baselines/decentralized.py", "add(na - rp.traction(speed) / rp.mass, -ca.inf, 0.0)",
        "add(na - rp.traction(speed) / 6.0, -ca.inf, 0.0)"),
    "nlp jit: the central planner ignores its jit setting": (
        "baselines/central_nlp.py", 'ipopt_solver("central", nlp, dict(opts, ipopt=ipopt), jit=cfg.jit)',
        'ipopt_solver("central", nlp, dict(opts, ipopt=ipopt), jit=False)'),
    "mode pool: cold starts not scheduled first": (
        "baselines/centralized.py", "key=lambda j: (tasks[j].warm, -self._last_iters.get(tasks[j].mode, 0)))",
        "key=lambda j: -self._last_iters.get(tasks[j].mode, 0))"),
    "mode pool: warm starts scheduled first": (
        "baselines/centralized.py", "key=lambda j: (tasks[j].warm, -self._last_iters.get(tasks[j].mode, 0)))",
        "key=lambda j: (not tasks[j].warm, -self._last_iters.get(tasks[j].mode, 0)))"),
    "mode pool: results left in the scheduling order": (
        "baselines/centralized.py", "            for j, o in zip(order, done):\n                outs[j] = o",
        "            for j, o in enumerate(done):\n                outs[j] = o"),
    "planner settings: a string taken as a bool": (
        "baselines/central_config.py", 'if type_name == "bool" and not isinstance(v, bool):', 'if False:'),
    "planner settings: a fractional count accepted": (
        "baselines/central_config.py", 'not isinstance(v, (int, float)) or int(v) != v:', 'not isinstance(v, (int, float)):'),
}
#: the tests a bug's file is checked with, where TESTS do not cover it
FILE_TESTS = {f"agents/{m}.py": ["tests/test_rllib_train.py"] for m in ("rllib_train", "rllib_filter", "rllib_ctde")}
FILE_TESTS.update({f"agents/{m}.py": ["tests/test_train.py", "tests/test_batched_training.py", "tests/test_touching.py"]
                   for m in ("batched_training", "vec_env")})
FILE_TESTS["agents/train.py"] = ["tests/test_train.py", "tests/test_rllib_train.py", "tests/test_crossing_input.py"]
FILE_TESTS["agents/ctde.py"] = ["tests/test_ctde.py"]
FILE_TESTS["agents/imitation.py"] = ["tests/test_imitation.py"]
FILE_TESTS["cabletow_env/scenarios.py"] = TESTS + ["tests/test_scenarios.py"]
FILE_TESTS["cabletow_env/joint_action.py"] = ["tests/test_env_api.py"]
FILE_TESTS["agents/ppo_policy.py"] = ["tests/test_ppo_policy.py", "tests/test_ctde.py"]
FILE_TESTS["agents/observation.py"] = ["tests/test_crossing_input.py", "tests/test_path_margin.py", "tests/test_batched_training.py",
                                       "tests/test_ppo_policy.py"]
FILE_TESTS["baselines/expert.py"] = TESTS + ["tests/test_expert.py"]
FILE_TESTS["baselines/decentralized.py"] = ["tests/test_decentralized.py", "tests/test_centralized.py"]
FILE_TESTS["baselines/central_config.py"] = TESTS + ["tests/test_centralized.py", "tests/test_decentralized.py"]
FILE_TESTS["baselines/centralized.py"] = TESTS + ["tests/test_centralized.py"]
FILE_TESTS["baselines/central_nlp.py"] = ["tests/test_centralized.py", "tests/test_nlp_compile.py"]
FILE_TESTS["baselines/nlp_compile.py"] = ["tests/test_nlp_compile.py"]
# the expert's planner helpers and perception, the baselines, the learned agents' data and selection
FILE_TESTS["baselines/global_planner.py"] = ["tests/test_global_planner.py", "tests/test_path_margin.py"]
FILE_TESTS["baselines/duality.py"] = ["tests/test_duality.py"]
FILE_TESTS["baselines/modes.py"] = ["tests/test_modes.py"]
FILE_TESTS["baselines/perception.py"] = ["tests/test_perception.py"]
FILE_TESTS["agents/numpy_actor.py"] = ["tests/test_numpy_actor.py"]
FILE_TESTS["agents/collect.py"] = ["tests/test_dataset.py"]
FILE_TESTS["agents/checkpoint_select.py"] = ["tests/test_checkpoint_select.py"]
FILE_TESTS["agents/bc_regularizer.py"] = ["tests/test_bc_regularizer.py"]
FILE_TESTS["agents/refeature.py"] = ["tests/test_refeature.py", "tests/test_waypoints_past_goal.py"]
FILE_TESTS["baselines/parallel.py"] = ["tests/test_pool_faults.py"]
FILE_TESTS["baselines/scripted.py"] = ["tests/test_scripted.py"]
FILE_TESTS["agents/dataset.py"] = ["tests/test_dataset.py"]
FILE_TESTS["agents/learning_curve.py"] = ["tests/test_learning_curve_cli.py"]
FILE_TESTS["cabletow_env/evaluation.py"] = ["tests/test_evaluation_ci.py", "tests/test_touching.py", "tests/test_backends.py"]
FILE_TESTS["cabletow_env/env.py"] = TESTS + ["tests/test_env_api.py", "tests/test_config.py"]
FILE_TESTS["cabletow_env/config.py"] = ["tests/test_config.py", "tests/test_bad_input.py"]
FILE_TESTS["cabletow_env/batched.py"] = TESTS + ["tests/test_batched.py"]
FILE_TESTS["cabletow_env/geometry.py"] = TESTS + ["tests/test_clearance.py"]
FILE_TESTS["cabletow_env/feasibility.py"] = ["tests/test_scenario_content.py"]
FILE_TESTS["cabletow_env/policy.py"] = ["tests/test_layering.py"]
FILE_TESTS["cabletow_env/params.py"] = TESTS + ["tests/test_params.py"]
FILE_TESTS["cabletow_env/report.py"] = ["tests/test_report.py"]
FILE_TESTS["cabletow_env/backends.py"] = ["tests/test_backends.py"]
FILE_TESTS["cabletow_env/rllib.py"] = ["tests/test_registration.py"]
FILE_TESTS["cabletow_env/render.py"] = ["tests/test_render.py"]
FILE_TESTS["agents/training_env.py"] = TESTS + ["tests/test_train.py"]
FILE_TESTS["agents/with_waypoints.py"] = ["tests/test_path_margin.py"]
FILE_TESTS["agents/detour.py"] = ["tests/test_detour.py"]
FILE_TESTS["cabletow_env/jit.py"] = ["tests/test_jit.py"]
FILE_TESTS["cabletow_env/metrics.py"] = TESTS + ["tests/test_batched.py", "tests/test_env_api.py"]
FILE_TESTS["cabletow_env/fingerprint.py"] = ["tests/test_fingerprint.py", "tests/test_ppo_policy.py", "tests/test_dataset.py",
                                             "tests/test_ctde.py"]
FILE_TESTS["agents/batched_training.py"] = FILE_TESTS["agents/batched_training.py"] + ["tests/test_detour.py"]
FILE_TESTS["agents/shield.py"] = TESTS + ["tests/test_detour.py"]


def run(name: str) -> tuple[bool, list[str]]:
    """Plant ``name``, run TESTS (or the file's FILE_TESTS); (caught, names of the failing tests)."""
    rel, old, new = BUGS[name]
    path = ROOT / rel
    original = path.read_text()
    if original.count(old) != 1:
        raise SystemExit(f"{name!r}: the text to replace occurs {original.count(old)} times in {rel}, not once; "
                         f"update BUGS in {Path(__file__).name}")
    try:
        path.write_text(original.replace(old, new))
        env = dict(os.environ, SDL_VIDEODRIVER="dummy", MPLBACKEND="Agg")
        out = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-m", "not slow",
                              *FILE_TESTS.get(rel, TESTS)],
                             cwd=ROOT, env=env, capture_output=True, text=True)
    finally:
        path.write_text(original)
    failed = [ln.split()[1].split("::", 1)[1] for ln in out.stdout.splitlines() if ln.startswith("FAILED ")]
    return out.returncode != 0, failed


def main(argv: list[str]) -> int:
    names = argv or list(BUGS)
    unknown = [n for n in names if n not in BUGS]
    if unknown:
        raise SystemExit(f"unknown bug(s) {unknown}; allowed: {list(BUGS)}")
    missed = 0
    print("| planted bug | caught | failing tests |\n|---|---|---|")
    for name in names:
        caught, failed = run(name)
        missed += not caught
        print(f"| {name} | {'yes' if caught else 'NO'} | {', '.join(f'`{t}`' for t in failed)} |", flush=True)
    return 1 if missed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
