"""``-q/--quiet`` and ``-v/--verbose`` on every command: quiet leaves stderr to warnings and
errors (no progress bars, no notes), verbose adds the library's per-step debug messages;
stdout is the same either way."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from hapsmodel.cli import COMMANDS, cli, main

DEMO_H5 = Path(__file__).resolve().parents[1] / "scenarios" / "demo.h5"
TINY = ["--generations", "2", "--pop-size", "8", "--n-max", "3", "--solver", "asdnsga2"]


def _cli(capsys: pytest.CaptureFixture[str], *args: Any) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as done:
        main([str(a) for a in args])
    out = capsys.readouterr()
    return int(done.value.code), out.out, out.err


def test_every_command_takes_quiet_and_verbose() -> None:
    for name in COMMANDS:
        options = {o for p in cli.get_command(None, name).params for o in p.opts}  # type: ignore[union-attr, arg-type]
        assert {"-q", "--quiet", "-v", "--verbose"} <= options, name


def test_quiet_and_verbose_change_stderr_only(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "r.h5"
    code, plain, noisy = _cli(capsys, "solve", DEMO_H5, *TINY, "-o", out, "--overwrite")
    assert code == 0 and "asdnsga2" in noisy  # the progress bar
    # quiet: no progress bar, and not the warm start's notes either
    code, quiet_out, quiet_err = _cli(capsys, "solve", DEMO_H5, *TINY, "-o", out, "--overwrite",
                                      "--warm-start", "sdp", "-q")  # fmt: skip
    assert code == 0 and quiet_err == ""
    assert quiet_out.startswith(f"wrote {out}\nPLAN ") and plain.startswith(f"wrote {out}\nPLAN ")
    code, _, verbose_err = _cli(capsys, "solve", DEMO_H5, *TINY, "-o", out, "--overwrite", "-v")
    assert code == 0 and "asdnsga2 step 2: 24 evaluations" in verbose_err
    # a warning stays under --quiet
    code, _, err = _cli(capsys, "export", out, "--scenario", tmp_path / "nope.h5", "-q")
    assert code == 2 and err.startswith("error: ")
