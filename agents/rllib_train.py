"""PPO on RLlib's new API stack for the cabletow team: one RLModule shared by every robot.

``cabletow train --config X --set train.framework=rllib`` (or ``train.framework: rllib`` in the YAML)
trains from the same config file as the SB3 path: the same env (``agents.training_env.TrainingEnv``:
the waypoint observation, curriculum stage 0's scenario, domain randomization, reward overrides), the
same PPO hyperparameters mapped to RLlib's names, and the section ``rllib`` for what only RLlib has.

=====================================  =============================================
config key                             RLlib
=====================================  =============================================
``ppo.learning_rate``                  ``lr``
``ppo.gamma``, ``ppo.gae_lambda``      ``gamma``, ``lambda_``
``ppo.clip_range``                     ``clip_param``
``ppo.ent_coef``, ``ppo.vf_coef``      ``entropy_coeff``, ``vf_loss_coeff``
``ppo.n_epochs``, ``ppo.batch_size``   ``num_epochs``, ``minibatch_size`` (env steps: / team size)
``ppo.n_steps`` x ``train.n_copies``   ``train_batch_size_per_learner`` (env steps, as SB3's rollout)
``ppo.net_arch``                       ``DefaultModelConfig(fcnet_hiddens=...)``
``ppo.policy: ctde``                   :class:`agents.rllib_ctde.CTDEPPOTorchRLModule`: the critic reads
                                       ``[own observation | global state]``, the actor its own part
``train.total_timesteps``              agent steps, as in SB3: the run stops when RLlib's
                                       ``num_env_steps_sampled_lifetime`` x team size (the mean over
                                       the copies with ``env.team_sizes``) reaches it
``env.mix``, ``env.team_sizes``        copy ``c`` of the runners' env copies runs the scene and team of
                                       SB3's copy ``c`` (:func:`copy_index`, :func:`copy_env`)
``rllib.num_env_runners``              ``env_runners(num_env_runners=...)`` (0: sample in the driver)
``rllib.num_envs_per_env_runner``      ``env_runners(num_envs_per_env_runner=...)``
``train.critic_warmup``                the learner (:func:`warmup_learner_class`) holds the actor
                                       fixed for this many agent steps while the critic learns
``train.normalize_obs``                ``env_to_module_connector``: one running mean/std for every
                                       robot (:mod:`agents.rllib_filter`), recorded with each checkpoint
``train.normalize_reward``             not available (null resolves to false; true is an error)
=====================================  =============================================

The env is :class:`CableTowMultiAgentEnv`: RLlib's ``ParallelPettingZooEnv`` with two fixes.
``render()`` calls the env's ``render()`` without arguments (the wrapper passes ``render_mode`` as
a positional argument, which PettingZoo's ``render(self)`` does not take), and ``__all__`` is true
as soon as every robot is done, terminated or truncated (the wrapper sets each ``__all__`` only when
every robot has that same flag; a team whose robots end with different flags would never reset).
The team reward is one shared number that RLlib adds up over the robots, so its
``episode_return_mean`` is n times the team's return; the run reports ``team_return_mean`` (the
mean over the robots of each robot's mean return, :func:`team_return`) beside it.

A run directory holds ``config.yaml``, ``checkpoints/iter_<k>`` (RLlib checkpoints, the last two
kept) with ``checkpoints/latest.json`` (the newest, its agent steps and iteration: what ``cabletow train
--resume`` continues from), ``final`` (the last one), ``tb/`` (TensorBoard scalars: team return, episode length, losses,
evaluations) and ``eval.jsonl`` (the evaluations of :func:`agents.train.evaluate_policy` every
``train.eval_every`` agent steps, the same hook as the SB3 path).  ``rllib:PATH`` runs a checkpoint
through the shared policy interface (:class:`RLlibPolicy`).
"""

from __future__ import annotations

import json
import shutil
import sys
import time
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from cabletow_env.policy import Policy

__all__ = ["CableTowMultiAgentEnv", "env_creator", "build_config", "train_rllib", "RLlibPolicy", "MODULE_ID",
           "ENV_NAME", "sb3_actor_to_rllib"]

MODULE_ID = "shared"
ENV_NAME = "cabletow_training"
INSTALL_HINT = "install RLlib with: pip install 'cabletow[rllib]' (ray[rllib] 2.61)"


def _rllib():
    try:
        import ray.rllib  # noqa: F401
    except ImportError as e:  # pragma: no cover - depends on the installation
        raise ValueError(f"train.framework 'rllib' needs RLlib, which is not installed; {INSTALL_HINT}") from e


def _wrapper_class():
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv

    class _Env(ParallelPettingZooEnv):
        def step(self, action_dict):
            obs, rew, term, trunc, infos = self.par_env.step(action_dict)
            done = all(term.get(a, False) or trunc.get(a, False) for a in action_dict)
            term["__all__"] = bool(term) and all(term.values())
            trunc["__all__"] = done and not term["__all__"]
            return obs, rew, term, trunc, infos

        def render(self):
            return self.par_env.render()

    return _Env


def CableTowMultiAgentEnv(par_env: Any):  # noqa: N802 - a class factory: RLlib is imported only when used
    """``par_env`` (a PettingZoo parallel env) as an RLlib ``MultiAgentEnv`` (see module docs)."""
    return _wrapper_class()(par_env)


#: creator calls per env runner (worker index) in this process: RLlib's vector copies' indices (see env_creator)
_CALLS: dict[int, int] = {}


def copy_index(config: Mapping[str, Any]) -> int:
    """Index ``c`` of the env copy being built, over all env runners: ``(worker - 1) x k + v`` for remote runner
    ``worker`` (1, 2, ...) and ``v`` for the driver's (worker 0), with ``k = rllib.num_envs_per_env_runner``.

    RLlib 2.61's ``MultiAgentEnvRunner.make_env`` builds the ``k`` copies of a runner one after another from
    one ``EnvContext`` whose ``vector_index`` is 0 for all of them, so ``v`` is counted here: the creator's
    calls for that worker in this process, modulo ``k`` (a runner that rebuilds its env builds all ``k``
    again, in order).  A plain mapping (not an ``EnvContext``) is copy 0 and is not counted."""
    worker = getattr(config, "worker_index", None)
    if worker is None:
        return 0
    k = max(1, int(config["rllib"]["num_envs_per_env_runner"]))
    calls = _CALLS.get(worker, 0)
    _CALLS[worker] = calls + 1
    return (max(int(worker), 1) - 1) * k + calls % k


def copy_env(cfg: Mapping[str, Any], c: int):
    """Env copy ``c`` of the run: the scene and team size that copy ``c`` has on the SB3 path
    (:func:`agents.train.copy_factory`), or stage 0's scene and ``env.n_robots``."""
    from .train import copy_factory

    sizes = cfg["env"]["team_sizes"]
    env = CableTowMultiAgentEnv(copy_factory(cfg, c)())
    if sizes:
        # RLlib's vector env takes every robot's spaces from copy 0: name the robots of the largest team there
        # (one space for all robots; the observation does not depend on the team size)
        obs, act = env.get_observation_space(env.possible_agents[0]), env.get_action_space(env.possible_agents[0])
        ids = [f"robot_{i}" for i in range(max(sizes))]
        env.observation_spaces = {a: obs for a in ids}
        env.action_spaces = {a: act for a in ids}
    return env


def env_copies(cfg: Mapping[str, Any]) -> int:
    """Env copies a run of ``cfg`` samples from: ``max(1, rllib.num_env_runners) x rllib.num_envs_per_env_runner``."""
    r = cfg["rllib"]
    return max(1, int(r["num_env_runners"])) * int(r["num_envs_per_env_runner"])


def mean_team_size(cfg: Mapping[str, Any]) -> float | None:
    """Mean team size over the run's env copies (``env.team_sizes``), or None without team sizes."""
    from .train import team_size_of_copy

    sizes = cfg["env"]["team_sizes"]
    if not sizes:
        return None
    m = max(1, len(cfg["env"]["mix"]))
    return float(np.mean([team_size_of_copy(sizes, c, m) for c in range(env_copies(cfg))]))


def env_creator(config: Mapping[str, Any]):
    """RLlib env creator: ``config`` is the resolved training config (``cabletow train``'s schema), in the
    env runners RLlib's ``EnvContext`` of it; the copy's scene and team size come from :func:`copy_index`."""
    return copy_env(dict(config), copy_index(config))


def _probe(cfg: Mapping[str, Any]) -> tuple[int, int]:
    """The training env of ``cfg``'s team size and per-robot observation size."""
    probe = env_creator(cfg)
    try:
        return len(probe.possible_agents), int(probe.get_observation_space(probe.possible_agents[0]).shape[0])
    finally:
        probe.close()


def team_size(cfg: Mapping[str, Any]) -> int:
    """Robots in the training env of ``cfg`` (the scenario's team when ``env.n_robots`` is not set)."""
    return _probe(cfg)[0]


def ctde_actor_dim(cfg: Mapping[str, Any]) -> int:
    """The actor's inputs of a ``ppo.policy: ctde`` run: the training observation without the global state."""
    from .ctde import GLOBAL_STATE_DIM

    return _probe(cfg)[1] - GLOBAL_STATE_DIM


def build_config(cfg: Mapping[str, Any], n: int | None = None):
    """RLlib ``PPOConfig`` for the resolved training config ``cfg`` (see the module's table); ``n``:
    the team size (default: :func:`team_size`)."""
    _rllib()
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig
    from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec
    from ray.tune.registry import register_env

    register_env(ENV_NAME, env_creator)
    p, t, r = cfg["ppo"], cfg["train"], cfg["rllib"]
    if not n or p["policy"] == "ctde":
        n_probe, obs_dim = _probe(cfg)
        n = int(n or n_probe)
    arch = p["net_arch"]
    hidden = list(arch["pi"]) if isinstance(arch, Mapping) else list(arch)
    model = DefaultModelConfig(fcnet_hiddens=hidden, fcnet_activation="tanh", vf_share_layers=False)
    spec = RLModuleSpec()
    if p["policy"] == "ctde":  # the critic reads [own | global state], the actor its own part (agents.rllib_ctde)
        import dataclasses

        from .rllib_ctde import CTDEPPOTorchRLModule

        from .ctde import GLOBAL_STATE_DIM

        spec = RLModuleSpec(module_class=CTDEPPOTorchRLModule,
                            model_config={**dataclasses.asdict(model), "actor_dim": obs_dim - GLOBAL_STATE_DIM})
    runners = dict(num_env_runners=int(r["num_env_runners"]), num_envs_per_env_runner=int(r["num_envs_per_env_runner"]))
    if t["normalize_obs"]:
        from .rllib_filter import make_connector

        runners["env_to_module_connector"] = make_connector
    return (
        PPOConfig()
        .environment(ENV_NAME, env_config=dict(cfg))
        .env_runners(**runners)
        .multi_agent(policies={MODULE_ID}, policy_mapping_fn=lambda agent_id, *a, **kw: MODULE_ID)
        .rl_module(rl_module_spec=MultiRLModuleSpec(rl_module_specs={MODULE_ID: spec}), model_config=model)
        .training(lr=float(p["learning_rate"]), gamma=float(p["gamma"]), lambda_=float(p["gae_lambda"]),
                  clip_param=float(p["clip_range"]), entropy_coeff=float(p["ent_coef"]),
                  vf_loss_coeff=float(p["vf_coef"]), num_epochs=int(p["n_epochs"]),
                  minibatch_size=max(1, int(int(p["batch_size"]) // (mean_team_size(cfg) or n))),
                  train_batch_size_per_learner=int(p["n_steps"]) * int(t["n_copies"]))
        .learners(learner_class=warmup_learner_class())
        .debugging(seed=int(t["seed"]))
    )


def warmup_learner_class():
    """RLlib's PPO torch learner with a switch ``actor_frozen`` (``train.critic_warmup``): while it is on, the
    loss sees the action distribution's inputs as ``x.detach() + 0 x``, so every actor parameter gets a
    zero gradient and Adam (whose moments stay zero) leaves it exactly where it is, while the critic (its own
    encoder: ``vf_share_layers`` is off) learns from the same batches; and the KL coefficient is not adapted
    (the KL of a frozen actor is 0, which would halve it every iteration).  It is the SB3 path's warm-up
    (``agents.ctde.CriticWarmup``): a fresh critic gives the first updates of a cloned actor the advantages
    of an untrained value function.  What it changed on this path: docs/results.md (``learned_rllib``)."""
    from ray.rllib.algorithms.ppo.torch.ppo_torch_learner import PPOTorchLearner
    from ray.rllib.core.columns import Columns

    class WarmupPPOTorchLearner(PPOTorchLearner):
        actor_frozen = False

        def compute_loss_for_module(self, *, module_id, config, batch, fwd_out):
            if self.actor_frozen:
                x = fwd_out[Columns.ACTION_DIST_INPUTS]
                fwd_out = {**fwd_out, Columns.ACTION_DIST_INPUTS: x.detach() + 0.0 * x}
            return super().compute_loss_for_module(module_id=module_id, config=config, batch=batch, fwd_out=fwd_out)

        def _update_module_kl_coeff(self, *, module_id, config, kl_loss):
            if not self.actor_frozen:
                super()._update_module_kl_coeff(module_id=module_id, config=config, kl_loss=kl_loss)

    return WarmupPPOTorchLearner


def _set_actor_frozen(algo: Any, frozen: bool) -> None:
    algo.learner_group.foreach_learner(lambda learner: setattr(learner, "actor_frozen", bool(frozen)))


def _scalar(result: Mapping[str, Any], *path: str) -> float | None:
    x: Any = result
    for k in path:
        if not isinstance(x, Mapping) or k not in x:
            return None
        x = x[k]
    try:
        return float(x)
    except (TypeError, ValueError):
        return None


def sb3_actor_to_rllib(path: str | Path, dst: Mapping[str, Any], waypoints: Mapping[str, Any] | None = None,
                       fold_normalization: bool = True, src: Any = None) -> dict[str, Any]:
    """The RLlib module state ``dst`` (``DefaultPPOTorchRLModule.state_dict()``) with the actor of the SB3 policy
    zip ``path`` (a ``cabletow train`` or ``cabletow imitate`` result, plain or CTDE) in place of its own.

    * The actor MLP goes to ``encoder.actor_encoder`` layer by layer, and the action head to the first half
      of ``pi``'s outputs (the means); the second half (RLlib's state-independent log std, as outputs) gets
      zero weights and SB3's ``log_std`` as bias.
    * With ``fold_normalization`` (a run without ``train.normalize_obs``) the observation statistics the SB3
      actor was trained with (``VecNormalize``) are folded into the first layer:
      ``W (x - m) / s + b = (W / s) x + (b - (W / s) m)`` with ``s = sqrt(var + eps)``. This is exact wherever
      no input lies beyond SB3's clip (10 standard deviations).  Without it the layer is copied as it is, and
      the run's observation filter starts from those statistics (:func:`_init_module_from`).
    * The critic stays as built (fresh): SB3's value head is in units of its reward normalization, which the
      RLlib path does not have.
    """
    import torch

    from .ppo_policy import PPOPolicy
    from .train import check_init_waypoints

    src = src if src is not None else PPOPolicy.load(path)  # ``src``: ``path`` already loaded
    check_init_waypoints(src, str(path), waypoints)
    sd = src.model.policy.state_dict()
    out = {k: v.clone() for k, v in dst.items()}
    layers = sorted({int(k.split(".")[2]) for k in sd if k.startswith("mlp_extractor.policy_net.")})
    dst_layers = sorted({int(k.split(".")[4]) for k in dst if k.startswith("encoder.actor_encoder.net.mlp.")})
    in_dim = int(out["encoder.actor_encoder.net.mlp.0.weight"].shape[1])
    if layers != dst_layers or src.actor_dim != in_dim:
        raise ValueError(f"train.init_from {str(path)!r}: its actor has layers {layers} over {src.actor_dim} inputs, "
                         f"the RLlib module {dst_layers} over {in_dim} (set ppo.net_arch to the policy's)")
    norm = src.meta.get("normalize")
    for i in layers:
        w = sd[f"mlp_extractor.policy_net.{i}.weight"].double()
        b = sd[f"mlp_extractor.policy_net.{i}.bias"].double()
        if i == layers[0] and norm and fold_normalization:
            d = src.actor_dim
            mean = torch.as_tensor(norm["mean"][:d], dtype=torch.float64)
            scale = torch.sqrt(torch.as_tensor(norm["var"][:d], dtype=torch.float64) + float(norm["epsilon"]))
            w = w / scale
            b = b - w @ mean
        key = f"encoder.actor_encoder.net.mlp.{i}"
        if out[f"{key}.weight"].shape != w.shape:
            raise ValueError(f"train.init_from {str(path)!r}: actor layer {i} is {tuple(w.shape)}, the RLlib module's "
                             f"{tuple(out[f'{key}.weight'].shape)} (set ppo.net_arch to the policy's)")
        out[f"{key}.weight"], out[f"{key}.bias"] = w.float(), b.float()
    a_w, a_b, log_std = sd["action_net.weight"], sd["action_net.bias"], sd["log_std"]
    k = a_w.shape[0]
    pw, pb = torch.zeros_like(out["pi.net.mlp.0.weight"]), torch.zeros_like(out["pi.net.mlp.0.bias"])
    pw[:k], pb[:k], pb[k:] = a_w, a_b, log_std
    out["pi.net.mlp.0.weight"], out["pi.net.mlp.0.bias"] = pw, pb
    return out


def _init_module_from(algo: Any, path: str, waypoints: Mapping[str, Any], normalize_obs: bool = False) -> None:
    """Put the actor of an SB3 policy zip into the learner's module and the env runners' copies; with
    ``normalize_obs`` the env runners' observation filter starts from the policy's ``VecNormalize`` statistics
    (:func:`agents.rllib_filter.stats_from_vecnormalize`)."""
    from .ppo_policy import PPOPolicy

    src = PPOPolicy.load(path)
    if normalize_obs:
        from .rllib_filter import stats_from_vecnormalize

        norm = src.meta.get("normalize")
        if not norm:
            raise ValueError(f"train.init_from {str(path)!r} was trained without observation statistics, so its actor "
                             "takes raw observations; set train.normalize_obs: false to fine-tune it")
        dim = int(algo.get_module(MODULE_ID).observation_space.shape[0])
        if len(norm["mean"]) < dim:
            raise ValueError(f"train.init_from {str(path)!r} has observation statistics for {len(norm['mean'])} inputs, "
                             f"the RLlib module takes {dim} (a CTDE module needs a CTDE policy's statistics); set "
                             "train.normalize_obs: false to start from its actor alone")
        seed_obs_filter(algo, stats_from_vecnormalize(norm, dim))
    state = sb3_actor_to_rllib(path, algo.get_module(MODULE_ID).state_dict(), waypoints,
                               fold_normalization=not normalize_obs, src=src)
    algo.learner_group.foreach_learner(lambda learner: learner.module[MODULE_ID].load_state_dict(state))
    algo.env_runner_group.sync_weights(from_worker_or_learner_group=algo.learner_group, inference_only=True)


#: what a checkpoint directory holds beside RLlib's own files: the env's physics/observation fingerprint and the
#: waypoint settings the module was trained with (``RLlibPolicy`` reads both)
META_FILE = "cabletow.json"


def checkpoint_meta(cfg: Mapping[str, Any]) -> dict[str, Any]:
    """What :data:`META_FILE` records of a run of ``cfg`` (beside what :func:`_save` adds): the training env's
    fingerprint, the waypoint settings and the safety filter's settings (``shield``, None without one: a module
    trained behind the filter acts through it, as SB3 checkpoints do)."""
    from cabletow_env.fingerprint import env_fingerprint

    from .train import _EnvFactory, _stage_scenario, shield_settings, waypoint_cfg

    env = _EnvFactory(dict(cfg), _stage_scenario(cfg, 0))()
    try:
        fp = env_fingerprint(env)
    finally:
        env.close()
    return {"fingerprint": fp, "waypoints": dict(waypoint_cfg(cfg)), "shield": shield_settings(cfg)}


def obs_filter_stats(algo: Any) -> dict[str, Any] | None:
    """The observation statistics of ``algo``'s env runners (:mod:`agents.rllib_filter`; RLlib merges the
    runners' into the local one after every training step), or None without ``train.normalize_obs``."""
    from ray.rllib.core import COMPONENT_ENV_TO_MODULE_CONNECTOR

    from .rllib_filter import SharedMeanStdFilter, filter_stats

    state = algo.env_runner_group.local_env_runner.get_state(components=COMPONENT_ENV_TO_MODULE_CONNECTOR)
    conn = state.get(COMPONENT_ENV_TO_MODULE_CONNECTOR, {}).get(SharedMeanStdFilter.__name__)
    return None if conn is None else filter_stats(conn)


def seed_obs_filter(algo: Any, state: Mapping[Any, Any]) -> None:
    """Set every env runner's :class:`~agents.rllib_filter.SharedMeanStdFilter` to ``state``."""
    from ray.rllib.core import COMPONENT_ENV_TO_MODULE_CONNECTOR

    from .rllib_filter import SharedMeanStdFilter

    full = {COMPONENT_ENV_TO_MODULE_CONNECTOR: {SharedMeanStdFilter.__name__: dict(state)}}
    algo.env_runner_group.foreach_env_runner(lambda runner: runner.set_state(full), local_env_runner=True)


def _save(algo: Any, path: Path, meta: Mapping[str, Any], steps: int) -> None:
    """``algo``'s checkpoint at ``path`` with its :data:`META_FILE` (and the observation statistics there)."""
    from .train import _atomic_json

    algo.save_to_path(str(path.resolve()))
    _atomic_json(path / META_FILE, {**meta, "obs_filter": obs_filter_stats(algo), "agent_steps": int(steps)})


def _write_latest(ckpt_dir: Path, name: str, steps: int, iteration: int) -> None:
    """``checkpoints/latest.json`` (written atomically): the newest kept checkpoint and its agent steps."""
    from .train import _atomic_json

    _atomic_json(ckpt_dir / "latest.json", {"checkpoint": name, "num_timesteps": int(steps), "iteration": int(iteration)})


def train_rllib(cfg: dict[str, Any], run_dir: str | Path, progress: bool = True, resume: bool = False) -> dict[str, Any]:
    """Train ``cfg`` with RLlib into ``run_dir`` (see module docs); returns a summary dict.

    ``resume``: continue the run in ``run_dir`` from the checkpoint that ``checkpoints/latest.json`` names (the
    module's weights, the optimizer, the env runners' state) with its step count, until ``train.total_timesteps``."""
    import ray
    import yaml
    from torch.utils.tensorboard import SummaryWriter

    from cabletow_env.backends import connect

    from .train import _stage_scenario, evaluate_policy

    _rllib()
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / "config.yaml").write_text(yaml.safe_dump(cfg, sort_keys=False))
    ckpt_dir = run_dir / "checkpoints"
    ckpt_dir.mkdir(exist_ok=True)
    t = cfg["train"]
    n = team_size(cfg)
    meta = checkpoint_meta(cfg)
    latest = None
    if resume:
        try:
            latest = json.loads((ckpt_dir / "latest.json").read_text())
        except (OSError, ValueError) as e:
            raise ValueError(f"cannot resume {run_dir}: no readable checkpoints/latest.json ({e})") from None
        if not (ckpt_dir / latest["checkpoint"]).is_dir():
            raise ValueError(f"cannot resume {run_dir}: checkpoints/latest.json names {latest['checkpoint']!r}, "
                             "which is not there")
    started = connect(None) if not ray.is_initialized() else False
    algo = build_config(cfg, n).build_algo()
    kept: list[Path] = []
    steps, it, last_eval, t0 = 0, 0, 0, time.time()
    try:
        if latest is None and t["init_from"]:
            from .train import waypoint_cfg

            _init_module_from(algo, t["init_from"], waypoint_cfg(cfg), bool(t["normalize_obs"]))
        if latest is not None:
            algo.restore_from_path(str((ckpt_dir / latest["checkpoint"]).resolve()))
            steps, it = int(latest["num_timesteps"]), int(latest["iteration"])
            last_eval = steps
            kept = sorted((p for p in ckpt_dir.glob("iter_*") if p.is_dir()), key=lambda p: int(p.name[5:]))
    except BaseException:  # a policy that does not fit: stop what was started, then say why
        algo.stop()
        if started:
            ray.shutdown()
        raise
    steps0 = steps
    # agent steps per env step: the team size, or the mean over the copies with env.team_sizes
    per_env_step = mean_team_size(cfg) or n
    warmup = int(t["critic_warmup"])
    writer = SummaryWriter(str(run_dir / "tb"))
    final_eval, interrupted = None, False
    lifetime0: float | None = None
    try:
        while steps < t["total_timesteps"]:
            frozen = steps < warmup  # this iteration's updates hold the actor (train.critic_warmup)
            if warmup:
                _set_actor_frozen(algo, frozen)
            try:
                res = algo.train()
            except KeyboardInterrupt:
                interrupted = True
                break
            it += 1
            env_steps = (_scalar(res, "num_env_steps_sampled_lifetime") or
                         _scalar(res, "env_runners", "num_env_steps_sampled_lifetime"))
            per_iter = _scalar(res, "env_runners", "num_env_steps_sampled")
            if lifetime0 is None:  # the counter this process started from (restored or 0), before this iteration
                lifetime0 = (env_steps or 0.0) - (per_iter or 0.0)
            if env_steps is not None:  # agent steps, SB3's unit, counted from the resumed step count
                steps = steps0 + int(round((env_steps - lifetime0) * per_env_step))
            ret = _scalar(res, "env_runners", "episode_return_mean")
            scalars = {"rollout/team_return_mean": team_return(res, n),
                       "rollout/episode_return_mean_summed_over_robots": ret,
                       "rollout/ep_len_mean": _scalar(res, "env_runners", "episode_len_mean"),
                       "train/policy_loss": _scalar(res, "learners", MODULE_ID, "policy_loss"),
                       "train/vf_loss": _scalar(res, "learners", MODULE_ID, "vf_loss"),
                       "train/entropy": _scalar(res, "learners", MODULE_ID, "entropy"),
                       "time/agent_steps_per_s": steps / max(time.time() - t0, 1e-9),
                       "train/actor_frozen": float(frozen)}
            for k, v in scalars.items():
                if v is not None:
                    writer.add_scalar(k, v, steps)
            if progress:
                tr = scalars["rollout/team_return_mean"]
                print(f"iter {it}: {steps}/{t['total_timesteps']} agent steps, team return "
                      f"{'-' if tr is None else f'{tr:.2f}'}", file=sys.stderr, flush=True)
            if t["checkpoint_every"] and (steps // t["checkpoint_every"] != (steps - 1) // t["checkpoint_every"]
                                          or it == 1):
                p = ckpt_dir / f"iter_{it}"
                _save(algo, p, meta, steps)
                _write_latest(ckpt_dir, p.name, steps, it)
                kept.append(p)
                while len(kept) > 2:
                    shutil.rmtree(kept.pop(0), ignore_errors=True)
            if t["eval_every"] and steps - last_eval >= t["eval_every"]:
                last_eval = steps
                final_eval = _evaluate(algo, cfg, meta, steps, writer, run_dir, evaluate_policy)
        final = run_dir / "final"
        _save(algo, final, meta, steps)
        last = ckpt_dir / f"iter_{it}"
        if not last.is_dir():  # the newest state is a checkpoint a resume can start from
            _save(algo, last, meta, steps)
            kept.append(last)
        _write_latest(ckpt_dir, last.name, steps, it)
        while len(kept) > 2:
            shutil.rmtree(kept.pop(0), ignore_errors=True)
        if t["eval_every"] and not interrupted:
            final_eval = _evaluate(algo, cfg, meta, steps, writer, run_dir, evaluate_policy)
    finally:
        writer.close()
        algo.stop()
        if started:
            ray.shutdown()
    wall = time.time() - t0
    return {"run_dir": str(run_dir), "framework": "rllib", "resumed_from": steps0 if resume else None,
            "num_timesteps": steps, "iterations": it,
            "agent_steps_per_s": (steps - steps0) / max(wall, 1e-9), "wall_s": wall, "final_eval": final_eval,
            "interrupted": interrupted, "checkpoint": str(run_dir / "final")}


def team_return(result: Mapping[str, Any], n: int) -> float | None:
    """The team's mean episode return from an RLlib result: the mean over the robots of each robot's mean return
    (``agent_episode_returns_mean``; every robot of a team gets the team reward, so each equals the team's
    return, whatever the team size; with the per-robot shaping, the mean robot's), or ``episode_return_mean`` / ``n``
    (RLlib's sum over the robots) without it."""
    per_agent = (result.get("env_runners") or {}).get("agent_episode_returns_mean")
    if isinstance(per_agent, Mapping) and per_agent:
        return float(np.mean([float(v) for v in per_agent.values()]))
    ret = _scalar(result, "env_runners", "episode_return_mean")
    return None if ret is None else ret / n


def _evaluate(algo: Any, cfg: Mapping[str, Any], meta: Mapping[str, Any], steps: int, writer: Any,
              run_dir: Path, evaluate_policy: Any) -> dict[str, Any]:
    """The run's evaluation, as on the SB3 path: every scene of ``env.mix`` (else stage 0's) with
    ``env.n_robots``; returns the row that ``eval.jsonl`` gets, ``{"step", "stage", scene: result, ...}``
    (the SB3 path's format)."""
    from .train import _stage_scenario

    t = cfg["train"]
    policy = RLlibPolicy(algo.get_module(MODULE_ID), name="rllib", waypoints=meta["waypoints"],
                         fingerprint=meta["fingerprint"], obs_filter=obs_filter_stats(algo), shield=meta["shield"])
    seeds = range(t["eval_seed"], t["eval_seed"] + t["eval_episodes"])
    scenes = list(dict.fromkeys(cfg["env"]["mix"])) or [_stage_scenario(cfg, 0)]
    results = {sc: evaluate_policy(policy, cfg["env"], sc, seeds) for sc in scenes}
    for sc, res in results.items():
        writer.add_scalar(f"eval/{sc}/success_rate", res["success_rate"], steps)
    row = {"step": steps, "stage": 0, **results}
    with (run_dir / "eval.jsonl").open("a") as f:
        f.write(json.dumps(row, default=float) + "\n")
    return row


class RLlibPolicy(Policy):
    """A trained RLlib module as a team policy: every robot runs the shared module on its observation.

    The module's action distribution is a diagonal Gaussian (mean | log std); the deterministic
    action is its mean, clipped to [-1, 1].  The observation is the one the module was trained on:
    the env observation plus the next A* waypoints, computed here as :class:`agents.ppo_policy.PPOPolicy`
    does (the waypoint settings of ``configs/train``'s ``observation`` section), normalized with the run's
    observation statistics when it had ``train.normalize_obs`` (``obs_filter``, :func:`agents.rllib_filter.normalize`;
    read from the checkpoint's :data:`META_FILE`, never updated here).  A module trained behind the LiDAR
    safety filter (train config ``shield``) acts through it with the recorded settings (``shield``).
    """

    name = "rllib"

    def __init__(self, module: Any, name: str = "rllib", waypoints: Mapping[str, Any] | None = None,
                 fingerprint: Mapping[str, Any] | None = None, allow_fingerprint_mismatch: bool = False,
                 obs_filter: Mapping[str, Any] | None = None, shield: Mapping[str, Any] | None = None):
        from .observation import DEFAULT_WAYPOINTS, PolicyInput

        self.module = module
        self.name = name
        self.input = PolicyInput({**DEFAULT_WAYPOINTS, **dict(waypoints or {})})
        self.fingerprint = dict(fingerprint) if fingerprint else None
        self.allow_fingerprint_mismatch = bool(allow_fingerprint_mismatch)
        self.obs_filter = dict(obs_filter) if obs_filter else None
        #: the module's inputs, and the actor's: fewer for a CTDE module (agents.rllib_ctde), whose remaining
        #: inputs, the critic's global state, are fed as zeros here
        self.module_dim = int(module.observation_space.shape[0])
        self.actor_dim = int(getattr(module, "actor_dim", self.module_dim))
        if self.obs_filter is not None:
            if len(self.obs_filter["mean"]) != self.module_dim:
                raise ValueError(f"RLlib policy {name!r}: its observation statistics have {len(self.obs_filter['mean'])} "
                                 f"entries, the module takes {self.module_dim}")
            d = self.actor_dim  # arrays once here, not lists converted at every step
            self._actor_filter = {"mean": np.asarray(self.obs_filter["mean"][:d], dtype=np.float64),
                                  "std": np.asarray(self.obs_filter["std"][:d], dtype=np.float64),
                                  "clip": float(self.obs_filter["clip"])}
        self.shield = None
        if shield:
            from .shield import Shield

            self.shield = Shield(**shield)
        self.env = None

    @classmethod
    def load(cls, path: str | Path, allow_fingerprint_mismatch: bool = False) -> "RLlibPolicy":
        """A checkpoint directory written by ``cabletow train`` with ``train.framework: rllib``; its
        :data:`META_FILE` gives the waypoint settings and the physics/observation fingerprint, which
        :meth:`reset` checks against the env (as for SB3 checkpoints)."""
        _rllib()
        from ray.rllib.core.rl_module.rl_module import RLModule

        root = Path(path)
        sub = root / "learner_group" / "learner" / "rl_module" / MODULE_ID
        if not sub.is_dir():
            raise ValueError(f"RLlib checkpoint not found: {str(path)!r} (expected a directory written by "
                             f"'cabletow train' with train.framework: rllib, holding {sub.relative_to(root)})")
        meta = {}
        if (root / META_FILE).is_file():  # the waypoints and fingerprint the module was trained with
            try:
                meta = json.loads((root / META_FILE).read_text())
            except ValueError as e:
                raise ValueError(f"RLlib checkpoint {str(path)!r}: {META_FILE} is not valid JSON ({e})") from None
        # absolute: RLlib reads checkpoints through pyarrow's file systems, which take a relative path for a
        # URI with an empty scheme and fail
        return cls(RLModule.from_checkpoint(str(sub.resolve())), name=f"rllib:{root.name}",
                   waypoints=meta.get("waypoints"), fingerprint=meta.get("fingerprint"),
                   allow_fingerprint_mismatch=allow_fingerprint_mismatch, obs_filter=meta.get("obs_filter"),
                   shield=meta.get("shield"))

    def reset(self, env: Any, seed: int | None = None) -> None:
        from .ppo_policy import check_fingerprint

        self.env = env
        self.input.reset(env, self.actor_dim, "the RLlib module")
        check_fingerprint(self.fingerprint, env, f"RLlib checkpoint {self.name!r}", self.allow_fingerprint_mismatch)
        if self.shield:
            self.shield.reset(env.unwrapped)

    def act(self, observations: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        import torch

        if not observations:
            return {}
        agents, obs = self.input(observations)
        raw = np.stack([observations[a] for a in agents]) if self.shield else None
        if self.obs_filter is not None:
            from .rllib_filter import normalize

            obs = normalize(obs, self._actor_filter)
        if self.actor_dim < self.module_dim:
            obs = np.concatenate([obs, np.zeros((obs.shape[0], self.module_dim - self.actor_dim), obs.dtype)], axis=1)
        with torch.no_grad():
            out = self.module.forward_inference({"obs": torch.as_tensor(obs, dtype=torch.float32)})
        logits = out["action_dist_inputs"].numpy()
        mean = logits[:, : logits.shape[1] // 2]
        actions = np.clip(mean, -1.0, 1.0).astype(np.float32)
        if self.shield:
            actions = self.shield(actions, raw)
        return {a: actions[k] for k, a in enumerate(agents)}
