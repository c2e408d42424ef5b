"""Every code block of the README and docs/*.md runs as written, from a copy of the repository.

A page's blocks run in order in one fresh copy of the repository (``../shared`` beside it, as
beside the real one), so a block may use the files an earlier block of the same page made.
``python`` blocks run as scripts, ``bash`` blocks with ``bash -euo pipefail``; ``text`` blocks
are output or diagrams and do not run; any other language fails the test. An HTML comment
on the line before a fence says how the block runs (docs/index.md, "How the docs are tested"):

* ``<!-- docs-test: slow -->`` - in the ``slow`` run only (a few minutes of work);
* ``<!-- docs-test: dry-run -->`` - in the ``slow`` run, every ``hapsmodel solve`` and
  ``hapsmodel compare`` of the block given ``--dry-run`` (it checks its inputs and options and
  prints its plan; used for runs of hours; other commands, e.g. a build, run as written);
* ``<!-- docs-test: ci -->`` - the set-up commands, which ``.ci/run`` itself runs verbatim;
* ``<!-- docs-test: bench -->`` - benchmark commands, each run by tests/test_benchmarks.py.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest
from test_benchmarks import SMOKE

REPO = Path(__file__).resolve().parents[1]
PAGES = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
RUNNABLE = ("bash", "python")
TAGS = ("slow", "dry-run", "ci", "bench")
_FENCE = re.compile(r"^```(?P<lang>[\w-]*)[^\n]*\n(?P<body>.*?)^```[ \t]*$", re.M | re.S)
_TAG = re.compile(r"<!--\s*docs-test:\s*(?P<tag>[\w-]+)\s*-->\s*$")
_COPY_IGNORE = shutil.ignore_patterns(".git", ".venv*", "__pycache__", "*.egg-info", ".ruff_cache")


@dataclass(frozen=True)
class Block:
    """One fenced code block of a page."""

    page: Path
    line: int
    lang: str
    body: str
    tag: str

    @property
    def where(self) -> str:
        return f"{self.page.relative_to(REPO)}:{self.line}"


def blocks_of(page: Path) -> list[Block]:
    """The page's fenced blocks, with the tag of the line before each."""
    text = page.read_text(encoding="utf-8")
    found = []
    for match in _FENCE.finditer(text):
        line = text.count("\n", 0, match.start()) + 1
        before = text[: match.start()].rstrip("\n").rsplit("\n", 1)[-1]
        tag = _TAG.search(before)
        found.append(
            Block(page, line, match["lang"], match["body"], tag["tag"] if tag else "")
        )
    return found


ALL_BLOCKS = [block for page in PAGES for block in blocks_of(page)]


def test_every_fence_names_a_known_language_and_tag() -> None:
    assert len(ALL_BLOCKS) >= 20
    for block in ALL_BLOCKS:
        assert block.lang in (*RUNNABLE, "text"), f"{block.where}: fence language {block.lang!r}"
        assert block.tag in ("", *TAGS), f"{block.where}: unknown docs-test tag {block.tag!r}"
        assert not (block.tag and block.lang == "text"), f"{block.where}: tag on a text block"


def test_ci_runs_the_readme_set_up_commands_verbatim() -> None:
    readme = [block for block in blocks_of(REPO / "README.md") if block.tag == "ci"]
    assert len(readme) == 2
    assert "pip install" in readme[0].body and "pytest" in readme[1].body
    script = (REPO / ".ci" / "run").read_text(encoding="utf-8")
    assert "docs-test: ci" in script  # .ci/run extracts and runs the README's blocks itself
    for block in ALL_BLOCKS:  # a ci block elsewhere repeats (part of) a README one
        if block.tag == "ci" and block.page.name != "README.md":
            assert any(block.body.strip() in r.body for r in readme), block.where


def test_every_benchmark_command_has_a_smoke_run() -> None:
    smoke = {script for script, _, _ in SMOKE}
    commands = [
        line.split("#", 1)[0].split()
        for block in ALL_BLOCKS
        if block.tag == "bench"
        for line in block.body.splitlines()
        if line.strip()
    ]
    assert commands
    for words in commands:
        assert words[:2] == ["python", "-m"] and words[2].startswith("benchmarks."), words
        script = words[2].removeprefix("benchmarks.")
        own_test = REPO / "tests" / f"test_{script}.py"  # e.g. test_bench_constraints.py
        assert script in smoke or "pytest.mark.bench" in own_test.read_text(), words


def _repository_files() -> list[str] | None:
    """The checkout's files that git does not ignore (None outside a git checkout)."""
    try:
        out = subprocess.run(
            ["git", "ls-files", "--cached", "--others", "--exclude-standard", "-z"],
            cwd=REPO, capture_output=True, check=True,
        )  # fmt: skip
    except (OSError, subprocess.CalledProcessError):
        return None
    return [name for name in out.stdout.decode().split("\0") if name]


def _workspace(tmp: Path) -> Path:
    """A copy of the repository (no ignored files: no earlier results, venvs or caches) with
    the real ``../shared`` beside it."""
    root = tmp / "repo"
    names = _repository_files()
    if names is None:
        shutil.copytree(REPO, root, ignore=_COPY_IGNORE, symlinks=True)
    for name in names or []:
        source = REPO / name
        if source.is_file():
            (root / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, root / name)
    shared = REPO.parent / "shared"
    if shared.is_dir():
        (tmp / "shared").symlink_to(shared, target_is_directory=True)
    return root


_DRY_RUN = """hapsmodel() {
    case "$1" in
        solve | compare) command hapsmodel "$@" --dry-run ;;
        *) command hapsmodel "$@" ;;
    esac
}
"""


def _run(block: Block, root: Path) -> None:
    env = os.environ | {"PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}"}
    if block.lang == "python":
        script = root / f".docs_block_{block.line}.py"
        script.write_text(block.body, encoding="utf-8")
        command = [sys.executable, str(script)]
    else:
        prefix = _DRY_RUN if block.tag == "dry-run" else ""
        command = ["bash", "-euo", "pipefail", "-c", prefix + block.body]
    out = subprocess.run(
        command, cwd=root, env=env, capture_output=True, text=True, timeout=900, check=False
    )
    assert out.returncode == 0, (
        f"{block.where} ({block.lang}) failed with exit code {out.returncode}:\n"
        f"{out.stdout[-3000:]}\n{out.stderr[-3000:]}"
    )


def _page_blocks(page: Path, slow: bool) -> list[Block]:
    run = [b for b in blocks_of(page) if b.lang in RUNNABLE and b.tag not in ("ci", "bench")]
    return run if slow else [b for b in run if not b.tag]


def _check_page(page: Path, tmp_path: Path, slow: bool, request: pytest.FixtureRequest) -> None:
    blocks = _page_blocks(page, slow)
    if not blocks:
        where = "" if slow else " outside the slow run (its tagged blocks run there)"
        pytest.skip(f"{page.name} has no code block to run{where}")
    if any("shared/data" in b.body or "wallstreet" in b.body for b in blocks):
        request.getfixturevalue("shared_data")  # skips (or fails in CI) without the data
    root = _workspace(tmp_path)
    for block in blocks:
        _run(block, root)


@pytest.mark.parametrize("page", PAGES, ids=[p.name for p in PAGES])
def test_page_code_runs(page: Path, tmp_path: Path, request: pytest.FixtureRequest) -> None:
    """The page's blocks that are not tagged slow."""
    _check_page(page, tmp_path, False, request)


@pytest.mark.slow
@pytest.mark.parametrize("page", PAGES, ids=[p.name for p in PAGES])
def test_page_code_runs_with_its_slow_blocks(
    page: Path, tmp_path: Path, request: pytest.FixtureRequest
) -> None:
    """All the page's blocks, the slow ones included, in order."""
    if not any(b.tag in ("slow", "dry-run") for b in blocks_of(page)):
        pytest.skip(f"{page.name} has no slow block (its blocks run in test_page_code_runs)")
    _check_page(page, tmp_path, True, request)
