"""Every ``hddpg ...`` command line in README.md and docs/*.md parses with the CLI's own parser.

The commands are taken from the docs' code blocks (``sh`` blocks whole, other blocks only lines
with a ``$`` prompt), continuation lines joined, shell variables of the block expanded, and parsed
by ``hddpg.cli.build_parser()`` without running anything: subcommands, flags and choices must
exist. A second check reads the Zenoh namespaces: a block that starts ``hddpg sim`` publishes
under its ``--namespace`` (default ``sim``), and every command beside it that consumes those keys
(serve, view, train, evaluate, record) must name a namespace that matches, as must a consumer that
connects to a sim on loopback. The dated training log is left out: it records the commands as
they were run, with options since retired. Every page's relative links must resolve, and every
``docs/results/`` path a page names must be on this branch or marked as being on the
``results-archive`` branch.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import re
import shlex
from dataclasses import dataclass
from pathlib import Path

import pytest

from hddpg import cli

ROOT = Path(__file__).resolve().parents[1]
LOG_PAGES = {"training_log.md"}
DOC_PAGES = [ROOT / "README.md"] + sorted(p for p in (ROOT / "docs").glob("*.md") if p.name not in LOG_PAGES)
SHELL_LANGS = {"sh", "bash", "shell", "console"}
SHELL_OPERATORS = {"&&", "||", ";", "|", "&"}
CONSUMERS = {"serve", "view", "train", "evaluate", "record"}
"""Subcommands that read a sim's keys (or write its cmd_vel) under a namespace."""
LOOPBACK = re.compile(r"/(127\.0\.0\.1|localhost|\[::1\]):")
ALL_PAGES = DOC_PAGES + [ROOT / "docs" / name for name in sorted(LOG_PAGES)] + sorted(ROOT.glob("models/*/MODEL_CARD.md"))
ARCHIVED = " *(results-archive)*"
"""How a page marks a results path that left this branch for ``results-archive``."""


@dataclass(frozen=True)
class DocCommand:
    """One ``hddpg`` invocation found in a doc: where it is and its arguments after ``hddpg``."""

    page: str
    line: int
    block: int
    argv: tuple[str, ...]

    def __str__(self) -> str:
        return f"{self.page}:{self.line}: hddpg {shlex.join(self.argv)}"


def code_blocks(text: str) -> list[tuple[str, int, list[str]]]:
    """The fenced code blocks of a Markdown text: (language, first line number, lines)."""
    blocks: list[tuple[str, int, list[str]]] = []
    lang, start, body = None, 0, []
    for number, line in enumerate(text.splitlines(), start=1):
        fence = re.match(r"\s*```(\S*)", line)
        if fence and lang is None:
            lang, start, body = fence[1], number + 1, []
        elif fence:
            blocks.append((lang, start, body))
            lang = None
        elif lang is not None:
            body.append(line)
    return blocks


def logical_lines(start: int, lines: list[str]) -> list[tuple[int, str]]:
    """Lines with their backslash continuations joined, each with the number of its first line."""
    out: list[tuple[int, str]] = []
    pending, first = "", start
    for number, line in enumerate(lines, start=start):
        if not pending:
            first = number
        if line.rstrip().endswith("\\"):
            pending += line.rstrip()[:-1] + " "
            continue
        out.append((first, pending + line))
        pending = ""
    if pending:
        out.append((first, pending))
    return out


def expand(line: str, variables: dict[str, str]) -> str:
    """``$NAME`` and ``${NAME}`` replaced by the block's assignments (unknown names kept)."""
    return re.sub(r"\$\{?([A-Za-z_]\w*)\}?", lambda m: variables.get(m[1], m[0]), line)


def remember_variables(line: str, variables: dict[str, str]) -> None:
    """Note ``NAME=value``, ``export NAME=value`` and ``for NAME in first ...`` of a shell line."""
    assign = re.match(r"\s*(?:export\s+)?([A-Za-z_]\w*)=(\S+)\s*$", line)
    loop = re.match(r"\s*for\s+([A-Za-z_]\w*)\s+in\s+(\S+)", line)
    if assign:
        variables[assign[1]] = assign[2]
    elif loop:
        variables[loop[1]] = loop[2].rstrip(";")


def hddpg_invocations(tokens: list[str]) -> list[list[str]]:
    """The argument lists after ``hddpg`` of each command in a tokenised shell line."""
    found, command = [], []
    for token in tokens + [";"]:
        if token in SHELL_OPERATORS:
            if command and Path(command[0]).name == "hddpg":
                found.append(command[1:])
            command = []
        else:
            command.append(token)
    return found


def doc_commands(page: Path, root: Path = ROOT) -> list[DocCommand]:
    """Every ``hddpg`` invocation in the code blocks of one page (named relative to ``root``)."""
    found: list[DocCommand] = []
    for block, (lang, start, lines) in enumerate(code_blocks(page.read_text())):
        variables: dict[str, str] = {}
        for number, line in logical_lines(start, lines):
            prompted = re.match(r"\s*\$ (.*)", line)
            if lang not in SHELL_LANGS and not prompted:
                continue
            line = prompted[1] if prompted else line
            remember_variables(line, variables)
            try:
                tokens = shlex.split(expand(line, variables), comments=True)
            except ValueError as err:
                raise AssertionError(f"{page.name}:{number}: not a shell line ({err}): {line}") from None
            for argv in hddpg_invocations(tokens):
                found.append(DocCommand(str(page.relative_to(root)), number, block, tuple(argv)))
    return found


ALL_COMMANDS = [c for page in DOC_PAGES for c in doc_commands(page)]


@pytest.fixture(scope="module")
def parser() -> argparse.ArgumentParser:
    return cli.build_parser()


def parse(parser: argparse.ArgumentParser, command: DocCommand) -> argparse.Namespace | None:
    """The parsed arguments of a doc command (None for ``--help``), or a failure naming it."""
    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            return parser.parse_args(cli._join_points(list(command.argv)))
    except SystemExit as stop:
        if stop.code == 0:
            return None
        pytest.fail(f"{command}\n  does not parse: {err.getvalue().strip().splitlines()[-1]}")


def test_the_docs_hold_commands() -> None:
    pages = {c.page for c in ALL_COMMANDS}
    assert "README.md" in pages and len(ALL_COMMANDS) > 50, sorted(pages)


def test_every_subcommand_is_documented() -> None:
    documented = {c.argv[0] for c in ALL_COMMANDS if c.argv}
    assert {name for name, _, _ in cli.SUBCOMMANDS} <= documented


def test_bench_help_names_every_bench() -> None:
    """The README's command table lists the benches `hddpg bench --help` offers."""
    readme = (ROOT / "README.md").read_text()
    missing = [name for name, _, _ in cli.BENCHES if f"`hddpg bench {name}`" not in readme]
    assert not missing, f"README.md does not name the benches {missing}"


@pytest.mark.parametrize("command", ALL_COMMANDS, ids=str)
def test_doc_command_parses(parser: argparse.ArgumentParser, command: DocCommand) -> None:
    parse(parser, command)


def path_match(a: str, b: str) -> bool:
    """Two namespaces name the same keys: equal, or one a path prefix of the other (sim, sim/0)."""
    a_parts, b_parts = a.strip("/").split("/"), b.strip("/").split("/")
    n = min(len(a_parts), len(b_parts))
    return bool(a) and bool(b) and a_parts[:n] == b_parts[:n]


def sim_namespaces(parser: argparse.ArgumentParser, commands: list[DocCommand]) -> list[str]:
    """The namespaces the ``hddpg sim`` servers among ``commands`` publish under."""
    spaces = []
    for command in commands:
        args = parse(parser, command) if command.argv and command.argv[0] == "sim" else None
        if args is not None and not (args.check or args.show):
            spaces.append(args.namespace)
    return spaces


def consumed_namespaces(args: argparse.Namespace) -> list[str]:
    """Where a consumer reads: its namespace, or for ``record`` the first part of each key."""
    if args.command == "record":
        return [f"{args.namespace}/{key}".strip("/").split("/")[0] for key in args.keys] or [args.namespace]
    return [args.namespace]


def namespace_problem(parser: argparse.ArgumentParser, command: DocCommand,
                      beside: list[DocCommand]) -> str | None:
    """Why a consumer would wait forever for the sim of its block (or on loopback), or None."""
    args = parse(parser, command)
    if args is None:
        return None
    sims = sim_namespaces(parser, beside)
    if not sims and not any(LOOPBACK.search(e) for e in args.connect):
        return None  # a robot, a router or the command's own embedded sim
    expected = sims or ["sim"]
    for space in consumed_namespaces(args):
        if not any(path_match(space, sim) for sim in expected):
            return (f"{command}\n  reads namespace {space!r}, but the sim beside it publishes under "
                    f"{expected}: add --namespace {expected[0]}")
    return None


@pytest.mark.parametrize("command", [c for c in ALL_COMMANDS if c.argv and c.argv[0] in CONSUMERS], ids=str)
def test_consumers_name_the_sims_namespace(parser: argparse.ArgumentParser, command: DocCommand) -> None:
    beside = [c for c in ALL_COMMANDS if (c.page, c.block) == (command.page, command.block)]
    problem = namespace_problem(parser, command, beside)
    assert problem is None, problem


def test_the_namespace_check_catches_a_server_that_waits_forever(parser: argparse.ArgumentParser,
                                                                 tmp_path: Path) -> None:
    """The own-maze recipe's old line: serve beside a sim, connected, without --namespace sim."""
    page = tmp_path / "page.md"
    page.write_text("```sh\nhddpg sim --mode realtime &\n"
                    "hddpg serve --bundle models/x --goal 2.5,1.5 \\\n    --connect tcp/127.0.0.1:7447\n"
                    "hddpg record --keys sim/scan odom --out run.mcap\n```\n"
                    "```sh\nhddpg view --connect tcp/127.0.0.1:7447 --namespace robot\n```\n")
    commands = doc_commands(page, root=tmp_path)
    problems = [namespace_problem(parser, c, [d for d in commands if d.block == c.block]) for c in commands]
    assert [p is not None for p in problems] == [False, True, True, True], problems
    assert "add --namespace sim" in problems[1] and "'odom'" in problems[2]


@pytest.mark.parametrize("page", ALL_PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_links_resolve(page: Path) -> None:
    text = page.read_text()
    broken = [m[1] for m in re.finditer(r"\]\(([^)\s#]+)(?:#[^)]*)?\)", text)
              if not re.match(r"[a-z]+:", m[1]) and not (page.parent / m[1]).exists()]
    named = [m[1] for m in re.finditer(r"`(docs/results/[^`\s{.]+(?:\.[a-z]+)?/?)`", text)
             if not text[m.end():].startswith(ARCHIVED) and not (ROOT / m[1]).exists()]
    assert not broken and not named, (f"{page.name}: links to nothing {broken}; results not here and not "
                                      f"marked{ARCHIVED}: {named}")
