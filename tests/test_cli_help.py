"""Help texts tell the truth and show no reST markup."""

from __future__ import annotations

import subprocess
import sys

import pytest


def help_text(*command: str) -> str:
    r = subprocess.run([sys.executable, "-m", "hddpg", *command, "--help"], capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 0, r.stderr
    return " ".join(r.stdout.split())


@pytest.mark.parametrize("command", [("bench",), ("bench", "sim"), ("bench", "train"), ("bench", "serve"),
                                     ("bench", "replay"), ("bench", "paper")])
def test_bench_help_shows_no_markup(command: tuple[str, ...]):
    text = help_text(*command)
    assert "``" not in text and ":mod:`" not in text and ":class:`" not in text


@pytest.mark.parametrize("command", ["train", "evaluate"])
def test_train_and_evaluate_say_they_start_their_own_sim(command: str):
    text = help_text(command)
    assert "with neither flag it starts its own 'hddpg sim' child process" in text
    assert "with neither flag it connects to" not in text
