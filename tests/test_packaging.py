"""Every importable subpackage ships: pyproject's package list names each folder with an __init__.py
(a hand-kept list once left exo_hri_bench.deploy out of the wheel; editable installs hide that)."""

from __future__ import annotations

from pathlib import Path

import tomllib

ROOT = Path(__file__).resolve().parents[1]


def test_the_package_list_names_every_subpackage():
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(cfg["packages"])
    found = {".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "exo_hri_bench").rglob("__init__.py")}
    found |= {".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "baselines").rglob("__init__.py")}
    assert not found - listed, f"pyproject.toml's packages omit {sorted(found - listed)}"
