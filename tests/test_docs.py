"""The README runs as written: every shell command and Python snippet in it is executed — here, or by
``.ci/run`` verbatim (set-up, tests and the main job) — so a README that lies fails CI. The Python
snippets of ``docs/`` run too; their ``exo-hri-bench`` commands (benchmarks of minutes to an hour) are
parsed by the CLI, so an option they name that does not exist, or a value it refuses, fails here."""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import click
import pytest

from exo_hri_bench.cli import parse_command

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
CI = ROOT / ".ci" / "run"
DOCS = sorted((ROOT / "docs").glob("*.md"))
_BLOCK = re.compile(r"```(bash|python)\n(.*?)```", re.S)


def _blocks(path: Path, lang: str) -> list[str]:
    return [body for kind, body in _BLOCK.findall(path.read_text()) if kind == lang]


def _commands(path: Path) -> list[str]:
    """Each shell command of ``path``'s bash blocks, continuation lines joined, comments dropped."""
    out = []
    for body in _blocks(path, "bash"):
        for line in body.replace("\\\n", " ").splitlines():
            line = re.sub(r"\s+#.*$", "", line).strip()
            if line and not line.startswith("#"):
                out.append(line)
    return out


def _ci_lines() -> set[str]:
    return {line.strip() for line in CI.read_text().splitlines()}


def test_readme_is_a_page_with_commands():
    assert README.stat().st_size <= 12 * 1024, "the README is a page: details go to docs/"
    assert _commands(README) and _blocks(README, "python")


def test_set_up_and_main_job_are_run_by_ci_verbatim():
    """The README's set-up, test and main-job lines are lines of .ci/run, as written."""
    ci = _ci_lines()
    readme = _commands(README)
    by_ci = [c for c in readme if not c.startswith(("exo-hri-bench rollout", "exo-hri-bench validate"))]
    assert by_ci, "the README has no set-up commands"
    missing = [c for c in by_ci if c not in ci]
    assert not missing, f"README commands that .ci/run does not run verbatim: {missing}"
    assert "exo-hri-bench reproduce --scenario weak --out runs/weak" in by_ci


@pytest.mark.slow
@pytest.mark.parametrize("command", [c for c in _commands(README) if c not in _ci_lines()])
def test_readme_command_runs(command, tmp_path):
    """The README's other commands, run as written in a scratch folder."""
    argv = shlex.split(command)
    assert argv[0] == "exo-hri-bench", f"unexpected README command {command!r}"
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    run = subprocess.run([sys.executable, "-m", "exo_hri_bench.cli", *argv[1:]], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr[-3000:]
    assert "wrote" in run.stdout


_SNIPPETS = [(p.name, i, code) for p in (README, *DOCS) for i, code in enumerate(_blocks(p, "python"))]


@pytest.mark.slow
@pytest.mark.parametrize(("doc", "index", "code"), _SNIPPETS, ids=[f"{d}-{i}" for d, i, _ in _SNIPPETS])
def test_python_snippet_runs(doc, index, code, tmp_path):
    """Every Python snippet of the README and docs/, as written, in a fresh interpreter."""
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    run = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True,
                         timeout=600)
    assert run.returncode == 0, f"{doc} snippet {index} failed:\n{code}\n{run.stderr[-3000:]}"


def _doc_cli_commands() -> list[tuple[str, str]]:
    return [(p.name, c) for p in DOCS for c in _commands(p) if c.startswith("exo-hri-bench ")]


@pytest.mark.parametrize(("doc", "command"), _doc_cli_commands())
def test_docs_commands_parse(doc, command, tmp_path, monkeypatch):
    """Every exo-hri-bench command in docs/ names a real command and options the CLI accepts, with
    values it accepts (parsed in a scratch folder, where ``--out`` folders are made; not run)."""
    monkeypatch.chdir(tmp_path)
    args = shlex.split(command)[1:]
    if "--key-file" in args:  # the key the docs' `device keygen` line makes first
        from exo_hri_bench.deploy.keys import write_key

        write_key(args[args.index("--key-file") + 1])
    check_parses(args, f"{doc}: {command!r}")


def check_parses(args: list[str], where: str) -> None:
    """Parse ``args`` as the CLI would before running the command."""
    ctx = parse_command(args)
    assert ctx.command is not None, where


@pytest.mark.parametrize("args", [["bench", "env", "--tsk", "weak_muscle"], ["bench", "envv"],
                                  ["bench", "env", "--episodes", "many"], ["leaderboard", "--seeds", "0"]])
def test_the_parse_check_catches_a_wrong_command(args, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises((AssertionError, click.ClickException)):
        check_parses(args, "made up")


_DATED = re.compile(r"\b[Pp]ackage \d+\.\d+(\.\d+)?\b|\b\d{1,2} (January|February|March|April|May|June|July|August|"
                    r"September|October|November|December)\b|\b20\d\d-\d\d-\d\d\b|\bon this (2-core )?machine\b")


@pytest.mark.parametrize("doc", DOCS, ids=[p.name for p in DOCS])
def test_docs_hold_no_dated_measurement_sittings(doc):
    """docs/ say what things are and how to use them; measured numbers live in generated result files
    (docs/results/) that they link to, not in prose tied to a package version or a date."""
    hits = [m.group(0) for m in _DATED.finditer(doc.read_text())]
    assert not hits, f"{doc.name} reads as a lab notebook: {hits[:5]}"


def test_the_dated_check_sees_a_sitting():
    assert _DATED.search("Measured on 16 December with package 0.10.0")


_LINK = re.compile(r"\]\(([^)#\s]+)(#[^)\s]*)?\)")


@pytest.mark.parametrize("doc", [README, *DOCS], ids=[p.name for p in (README, *DOCS)])
def test_relative_links_resolve(doc):
    """Every relative link of the README and docs/ names a file that exists (results files included)."""
    links = [m.group(1) for m in _LINK.finditer(doc.read_text())]
    local = [t for t in links if not t.startswith(("http://", "https://", "mailto:"))]
    missing = [t for t in local if not (doc.parent / t).exists()]
    assert not missing, f"{doc.name} links to missing files: {missing}"
