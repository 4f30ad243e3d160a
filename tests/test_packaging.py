"""Packaging metadata: the license as an SPDX string with its file, and the entry points pyproject declares."""

import sys
from importlib import metadata
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

tomllib = pytest.importorskip("tomllib") if sys.version_info >= (3, 11) else pytest.importorskip("tomli")


def test_license_is_an_spdx_string_with_the_mit_file():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert project["license"] == "MIT" and project["license-files"] == ["LICENSE"]
    text = (ROOT / "LICENSE").read_text()
    assert text.startswith("MIT License") and "the cabletow authors" in text
    assert metadata.metadata("cabletow")["License-Expression"] == "MIT"  # what the install recorded


def test_installed_entry_points_match_pyproject():
    eps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["entry-points"]
    for group in ("cabletow.policies", "cabletow.commands"):
        installed = {ep.name: ep.value for ep in metadata.entry_points(group=group)}
        assert installed == eps[group], f"reinstall (make install): {group} differs from pyproject.toml"
