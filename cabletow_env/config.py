"""Loading and validating configuration data from ``configs/``.

The YAML files are installed with the package (as ``cabletow_configs``) and
also read from a source checkout, so the same names work everywhere.  Every
merge of user values into defaults is validated: an unknown key raises a
``ValueError`` that names the key, where it was found and the allowed keys.
"""

from __future__ import annotations

import copy
import difflib
import math
from importlib import resources
from pathlib import Path
from typing import Any, Mapping

import yaml

__all__ = ["config_path", "find_config", "load_yaml", "load_defaults", "merge_checked", "suggest", "ConfigError",
           "YAML_MAX_BYTES", "YAML_MAX_DEPTH", "YAML_MAX_NODES"]

# Limits on YAML input.  The largest shipped file (configs/defaults.yaml) is under 4 kB, about 150 nodes
# after alias expansion and 4 levels deep, so these leave ample room for real files while a
# billion-laughs file (aliases of aliases: about 10**9 nodes once expanded) or a 3,000-deep nesting
# (a RecursionError in PyYAML's recursive composer) is refused before anything is built from it.
YAML_MAX_BYTES = 1_000_000
YAML_MAX_DEPTH = 64
YAML_MAX_NODES = 100_000


class ConfigError(ValueError):
    """A configuration value or key is not allowed."""


def _config_root() -> Path:
    try:
        root = resources.files("cabletow_configs")
        p = Path(str(root))
        if (p / "defaults.yaml").exists():
            return p
    except (ModuleNotFoundError, TypeError):
        pass
    return Path(__file__).resolve().parent.parent / "configs"


def config_path(*parts: str) -> Path:
    """Path of a file under the configs directory (installed or checkout)."""
    return _config_root().joinpath(*parts)


def find_config(spec: str | Path, kind: str) -> Path:
    """The config file ``spec`` names: a path, or one of the files shipped under ``configs/<kind>/``.

    An existing file wins.  Otherwise a bare name (``open_field``, ``open_field.yaml``) or the
    file's path in a source checkout (``configs/train/open_field.yaml``, ``train/open_field.yaml``)
    resolves to the shipped file of that name, so those spellings work from any directory, as
    scenario names do.  Anything else raises :class:`ConfigError` listing the shipped names.
    """
    p = Path(spec)
    if p.is_file():
        return p
    shipped = config_path(kind)
    parts = p.parts
    as_shipped = len(parts) == 1 or (len(parts) >= 2 and parts[-2] == kind
                                      and (len(parts) == 2 or parts[-3] == "configs"))
    if as_shipped:
        cand = shipped / (p.name if p.suffix in (".yaml", ".yml") else f"{p.name}.yaml")
        if cand.is_file():
            return cand
    names = sorted(q.stem for q in shipped.glob("*.yaml"))
    raise ConfigError(f"config file not found: {spec} (not a file, nor a shipped {kind} config: {', '.join(names)})")


class _LimitedLoader(yaml.SafeLoader):
    """``SafeLoader`` whose composer refuses nesting deeper than :data:`YAML_MAX_DEPTH`."""

    def __init__(self, stream, where: str):
        super().__init__(stream)
        self._depth = 0
        self._where = where

    def compose_node(self, parent, index):
        self._depth += 1
        try:
            if self._depth > YAML_MAX_DEPTH:
                raise ConfigError(f"{self._where}: YAML nested deeper than {YAML_MAX_DEPTH} levels; "
                                  "config files are a few levels deep")
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1


def _expanded_size(node: yaml.Node, memo: dict[int, int]) -> int:
    """Number of nodes once every alias is expanded (memoized per node, so linear in the distinct nodes)."""
    k = id(node)
    if k in memo:
        return memo[k]
    memo[k] = YAML_MAX_NODES + 1  # a node that contains itself (a recursive alias) expands without end
    if isinstance(node, yaml.SequenceNode):
        n = 1 + sum(_expanded_size(c, memo) for c in node.value)
    elif isinstance(node, yaml.MappingNode):
        n = 1 + sum(_expanded_size(a, memo) + _expanded_size(b, memo) for a, b in node.value)
    else:
        n = 1
    memo[k] = n
    return n


def load_yaml(path: str | Path) -> dict[str, Any]:
    """Read a YAML mapping from ``path`` with limits on size, nesting depth and alias expansion.

    Errors (missing file, a directory, too large, too deep, too many nodes once aliases are expanded,
    invalid YAML, a top level that is not a mapping) raise :class:`ConfigError` naming the file."""
    path = Path(path)
    if not path.exists():
        raise ConfigError(f"config file not found: {path}")
    if not path.is_file():
        raise ConfigError(f"{path} is a directory, not a YAML file")
    size = path.stat().st_size
    if size > YAML_MAX_BYTES:
        raise ConfigError(f"{path}: {size} bytes, larger than the {YAML_MAX_BYTES}-byte limit for a YAML config")
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as e:
        raise ConfigError(f"{path}: cannot be read as text: {e}") from e
    loader = _LimitedLoader(text, str(path))
    try:
        node = loader.get_single_node()
        if node is not None and _expanded_size(node, {}) > YAML_MAX_NODES:
            raise ConfigError(f"{path}: more than {YAML_MAX_NODES} YAML nodes once aliases are expanded "
                              "(an alias bomb?); config files are a few hundred nodes")
        data = loader.construct_document(node) if node is not None else None
    except yaml.YAMLError as e:
        raise ConfigError(f"{path}: not valid YAML: {e}") from e
    finally:
        loader.dispose()
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: top level must be a mapping, got {type(data).__name__}")
    return data


_DEFAULTS: dict[str, Any] | None = None


def load_defaults() -> dict[str, Any]:
    """A fresh copy of ``configs/defaults.yaml``."""
    global _DEFAULTS
    if _DEFAULTS is None:
        _DEFAULTS = load_yaml(config_path("defaults.yaml"))
    return copy.deepcopy(_DEFAULTS)


def suggest(key: str, allowed: list[str]) -> str:
    """`` (did you mean 'x'?)`` for the closest of ``allowed`` to ``key``, or an empty string."""
    close = difflib.get_close_matches(key, allowed, n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def merge_checked(base: dict[str, Any], override: Mapping[str, Any] | None, where: str = "config",
                  open_keys: tuple[str, ...] = ()) -> dict[str, Any]:
    """Return ``base`` updated with ``override``, recursively.

    Keys of ``override`` must exist in ``base`` (else :class:`ConfigError`
    naming the key and the allowed ones).  Values replace defaults of the same
    kind: mappings merge, numbers stay numbers, booleans stay booleans.
    ``open_keys`` name sub-mappings whose keys are free (e.g. load presets).
    """
    out = copy.deepcopy(base)
    if override is None:
        return out
    if not isinstance(override, Mapping):
        raise ConfigError(f"{where}: expected a mapping, got {type(override).__name__}")
    for key, value in override.items():
        if key not in base:
            allowed = sorted(base)
            raise ConfigError(
                f"{where}: unknown key {key!r}{suggest(str(key), allowed)}; allowed keys: {', '.join(allowed)}"
            )
        default = base[key]
        sub = f"{where}.{key}"
        if isinstance(default, Mapping) and key not in open_keys:
            out[key] = merge_checked(dict(default), value, sub, open_keys)
        elif isinstance(default, Mapping):
            if not isinstance(value, Mapping):
                raise ConfigError(f"{sub}: expected a mapping, got {value!r}")
            merged = copy.deepcopy(dict(default))
            merged.update(copy.deepcopy(dict(value)))
            out[key] = merged
        else:
            out[key] = _check_scalar(default, value, sub)
    return out


def _check_scalar(default: Any, value: Any, where: str) -> Any:
    if default is None:
        return value
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: expected true or false, got {value!r}")
        return value
    if isinstance(default, (int, float)):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{where}: expected a number, got {value!r}")
        if not math.isfinite(value):
            raise ConfigError(f"{where}: expected a finite number, got {value!r}")
        if isinstance(default, int) and not isinstance(default, bool) and isinstance(value, float) and not value.is_integer():
            raise ConfigError(f"{where}: expected an integer, got {value!r}")
        return type(default)(value) if isinstance(default, int) else float(value)
    if isinstance(default, str) and not isinstance(value, str):
        raise ConfigError(f"{where}: expected a string, got {value!r}")
    if isinstance(default, list) and not isinstance(value, (list, tuple)):
        raise ConfigError(f"{where}: expected a list, got {value!r}")
    return value
