"""The README's Tour runs verbatim: each command gives the exit code and the line the README quotes beside it.

It runs on a copy of the checkout (pyproject.toml, ontology/, examples/), so the Tour's
``sdt onto import`` edits the copy's Turtle, never the real one; outputs land in the copy's out/.
The "Using Claude" commands run without a key and must stop with the one-line key error.
"""
from __future__ import annotations

import hashlib
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")
_EXPECT = re.compile(r'^exit (\d+)(?: · "(.*)")?$')
NOT_RUN = ("sdt serve",)  # runs until stopped; tests/test_service.py covers it


def _section(title: str) -> str:
    m = re.search(rf"^## {re.escape(title)}\n(.*?)(?=^## )", README, re.S | re.M)
    assert m, f"README has no '## {title}' section"
    return m.group(1)


def _blocks(section: str, lang: str) -> list[str]:
    return re.findall(rf"```{lang}\n(.*?)```", section, re.S)


def tour_commands() -> list[tuple[str, int | None, str]]:
    """(command, exit code, quoted figure) for each line of the Tour's bash block; exit None: not run."""
    out = []
    for line in _blocks(_section("Tour"), "bash")[0].splitlines():
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        command, _, comment = line.partition("  # ")
        m = _EXPECT.match(comment.strip())
        if m is None:
            out.append((command.strip(), None, ""))
        else:
            out.append((command.strip(), int(m.group(1)), (m.group(2) or "").replace('\\"', '"')))
    return out


def _checkout_copy(tmp: Path) -> Path:
    work = tmp / "checkout"
    work.mkdir()
    shutil.copy2(ROOT / "pyproject.toml", work / "pyproject.toml")
    ignore = shutil.ignore_patterns("__pycache__", ".sdt-edit")
    for d in ("ontology", "examples"):
        shutil.copytree(ROOT / d, work / d, ignore=ignore)
    return work


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env.pop("ANTHROPIC_API_KEY", None)
    env["PATH"] = str(Path(sys.executable).parent) + os.pathsep + env.get("PATH", "")  # `sdt`, `python` of this venv
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def _digest(directory: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(directory.iterdir()) if p.is_file()}


def test_every_tour_line_says_what_it_gives() -> None:
    cmds = tour_commands()
    assert len(cmds) >= 10
    assert [c for c, code, _ in cmds if code is None and not c.startswith(NOT_RUN)] == []
    assert all(figure for _, code, figure in cmds if code is not None)
    assert not any(re.search(r"(^|\s)-o\s+(?!out/)", c) or re.search(r"--(plot|json)\s+(?!out/)", c) for c, _, _ in cmds)


@pytest.mark.slow
@pytest.mark.timeout(1200)
def test_the_readme_tour_runs_verbatim(tmp_path: Path) -> None:
    work = _checkout_copy(tmp_path)
    real_before = _digest(ROOT / "ontology")
    env = _env()
    bad: list[str] = []
    for command, code, figure in tour_commands():
        if code is None:
            continue
        p = subprocess.run(["bash", "-c", command], cwd=work, env=env, capture_output=True, text=True, timeout=600)
        said = p.stdout + p.stderr
        if p.returncode != code or figure not in said:
            bad.append(f"{command}\n  -> exit {p.returncode} (README: {code}); {figure!r} "
                       f"{'found' if figure in said else 'not found'} in:\n{said[-1500:]}")
    assert bad == [], "\n\n".join(bad)
    assert (work / "out" / "noise.png").read_bytes()[:4] == b"\x89PNG"
    assert '"teacup"@en' in (work / "ontology" / "sdt-objects.ttl").read_text(encoding="utf-8")  # the edit landed
    assert _digest(ROOT / "ontology") == real_before  # in the copy only
    assert not (work / "sdt.owl").exists()  # nothing written to the checkout's root


@pytest.mark.timeout(300)
def test_the_tour_python_snippet_runs(tmp_path: Path) -> None:
    (code,) = _blocks(_section("Tour"), "python")
    p = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=_env(), capture_output=True, text=True,
                       timeout=280)
    assert p.returncode == 0, p.stderr[-2000:]
    assert "True" in p.stdout or "False" in p.stdout


def test_using_claude_names_the_key_model_and_cache_variables_and_labels_the_cost_an_estimate() -> None:
    text = _section("Using Claude")
    for needle in ("ANTHROPIC_API_KEY", "SDT_CLAUDE_MODEL", "SDT_CACHE_DIR", "sdt plan", "sdt eval",
                   "estimate", "not a measured LLM run", "noisy:P[:NAME]"):
        assert needle in text, needle


def test_the_claude_commands_stop_with_one_line_without_a_key(tmp_path: Path) -> None:
    (block,) = _blocks(_section("Using Claude"), "bash")
    commands = [line.partition("  # ")[0].strip() for line in block.splitlines() if line.startswith("sdt ")]
    assert len(commands) == 2
    for command in commands:
        p = subprocess.run(["bash", "-c", command], cwd=tmp_path, env=_env(), capture_output=True, text=True, timeout=120)
        assert p.returncode == 2, (command, p.stderr)
        assert p.stderr.count("\n") == 1 and "ANTHROPIC_API_KEY is not set" in p.stderr
