"""Layering: cabletow_env imports nothing from baselines/agents; policies and sub-commands come from entry points."""

import pkgutil
import subprocess
import sys
from importlib import metadata

import numpy as np
import pytest

import cabletow_env
from cabletow_env import cli
from cabletow_env.evaluation import make_env, run_episode
from cabletow_env.policy import Policy, make_policy, policy_names, register_policy

ABOVE = ("baselines", "agents")


def _fresh(code: str) -> str:
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    return out.stdout.strip()


def _loaded_above(imports: str) -> list[str]:
    code = (f"import sys\n{imports}\n"
            f"print(sorted(m for m in sys.modules if m.split('.')[0] in {ABOVE!r}))")
    return eval(_fresh(code))


def test_no_cabletow_env_module_imports_baselines_or_agents():
    modules = sorted(m.name for m in pkgutil.iter_modules(cabletow_env.__path__))
    assert {"policy", "cli", "evaluation", "env", "joint_action", "rllib"} <= set(modules)
    imports = "\n".join(f"import cabletow_env.{m}" for m in modules)
    assert _loaded_above(imports) == []


def test_cli_imports_a_provider_only_when_its_command_is_named():
    assert _loaded_above("from cabletow_env.cli import build_parser\nbuild_parser(['run', '--policy', 'x'])") == []
    loaded = _loaded_above("from cabletow_env.cli import build_parser\nbuild_parser(['bench', 'planner', '--n', '1'])")
    assert "baselines.bench_planner" in loaded and not any(m.startswith("agents") for m in loaded)


def test_declared_policies_are_registered():
    names = {ep.name for ep in metadata.entry_points(group="cabletow.policies")}
    assert {"random", "scripted", "expert", "best", "ppo"} <= names
    assert {"random", "scripted", "expert", "expert:PATH", "ppo:PATH", "best"} <= set(policy_names())


def test_user_class_by_module_and_name_runs_an_episode():
    pol = make_policy("tests_helpers_module:MyPolicy", gain=0.0)
    assert type(pol).__name__ == "MyPolicy" and pol.name == "tests_helpers_module:MyPolicy"
    res = run_episode(make_env("open_field", max_cycles=5), pol, seed=0)
    assert pol.calls == 5 and res.metrics["steps"] == 5
    assert res.metrics["policy"] == "tests_helpers_module:MyPolicy"
    assert make_policy("tests_helpers_module:NamedPolicy").name == "named"  # a class's own name is kept


def test_user_class_on_the_command_line(capsys):
    assert cli.main(["run", "--policy", "tests_helpers_module:MyPolicy", "--scenario", "open_field",
                     "--max-cycles", "3"]) == 0
    assert "tests_helpers_module:MyPolicy" in capsys.readouterr().out


@pytest.mark.parametrize("name,message", [
    ("tests_helpers_module:NotAPolicy", "built a NotAPolicy, which is not a cabletow_env.policy.Policy"),
    ("tests_helpers_module:Missing", "module 'tests_helpers_module' has no attribute 'Missing'"),
    ("no_such_module_xyz:Cls", "unknown policy 'no_such_module_xyz:Cls'.*allowed: .*scripted"),
    ("random:5", "policy 'random' takes no argument"),
    ("", "non-empty string"),
])
def test_bad_policy_names(name, message):
    with pytest.raises(ValueError, match=message):
        make_policy(name)


def test_register_policy_in_process_gets_the_argument():
    class Const(Policy):
        def __init__(self, v):
            self.v = v

        def act(self, obs):
            return {a: np.full(3, self.v, np.float32) for a in obs}

    register_policy("const_test", lambda arg, **kw: Const(float(arg)))
    assert make_policy("const_test:0.25").v == 0.25
    assert "const_test" in policy_names()
    with pytest.raises(ValueError, match="without ':'"):
        register_policy("a:b", lambda arg: None)



def test_a_policy_registered_in_process_wins_over_an_installed_one_of_the_same_name(monkeypatch):
    """"random" is an entry point of pyproject.toml (baselines' uniform random policy); registering "random" in
    the running process replaces it there: make_policy("random:0.5") builds the registered policy with the
    argument 0.5, and "random" is listed once."""
    import cabletow_env.policy as policy_mod

    monkeypatch.setattr(policy_mod, "_LOCAL", {})  # the registration ends with the test

    class Const(Policy):
        def __init__(self, v):
            self.v = v

        def act(self, obs):
            return {a: np.full(3, self.v, np.float32) for a in obs}

    assert type(make_policy("random")).__name__ != "Const"
    register_policy("random", lambda arg, **kw: Const(float(arg)))
    pol = make_policy("random:0.5")
    assert isinstance(pol, Const) and pol.v == 0.5
    assert policy_names().count("random") == 1

def test_a_sub_command_is_one_entry_point(monkeypatch, capsys):
    """What `collect = "agents.collect"` in pyproject.toml does, with a module of the tests."""
    eps = dict(cli.entry_points(cli.COMMAND_GROUP))
    eps["collect"] = metadata.EntryPoint("collect", "tests_helpers_module", cli.COMMAND_GROUP)
    eps["extra.thing"] = metadata.EntryPoint("extra.thing", "tests_helpers_module", cli.COMMAND_GROUP)
    monkeypatch.setattr(cli, "entry_points", lambda group: eps)
    assert cli.main(["collect", "--times", "2"]) == 7
    assert capsys.readouterr().out.strip() == "collected collected"
    assert cli.main(["extra", "thing", "--times", "1"]) == 7  # a new group name makes a command group
    assert "a sub-command from a user's module" in cli.build_parser(["--help"]).format_help()  # its HELP text


def test_provided_commands_are_declared():
    names = {ep.name for ep in metadata.entry_points(group="cabletow.commands")}
    assert {"train", "bench.planner", "bench.train"} <= names
