"""Packaging: the packages are discovered, not listed (a hand-kept list once left exo_hri_bench.deploy
out of the wheel, which editable installs hide), and CI builds the wheel and runs it outside the tree
(``.ci/wheel``)."""

from __future__ import annotations

import ast
from pathlib import Path

import tomllib

ROOT = Path(__file__).resolve().parents[1]


def test_no_package_list_is_kept_by_hand():
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    assert "packages" not in cfg, "pyproject.toml lists packages by hand: setup.py discovers them"
    calls = [n for n in ast.walk(ast.parse((ROOT / "setup.py").read_text()))
             if isinstance(n, ast.Call) and getattr(n.func, "id", None) == "find_packages"]
    assert calls, "setup.py does not discover the packages with find_packages"


def test_ci_builds_and_runs_the_wheel():
    run = (ROOT / ".ci" / "run").read_text()
    assert "bash .ci/wheel" in run
    wheel = (ROOT / ".ci" / "wheel").read_text()
    for step in ("pip wheel", "venv", "exo-hri-bench\" --help", "env.step"):
        assert step in wheel, step
