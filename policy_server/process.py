"""Run ``hddpg serve`` as a child process (bundle evaluation in the sim, benchmarks, tests):
the policy exactly as it ships, in a process of its own."""

from __future__ import annotations

from pathlib import Path

from hddpg.child import ChildCommand, ChildStartError


class ServerStartError(ChildStartError):
    """The child server exited or did not report ready in time; the message carries its stderr."""


class ServerProcess(ChildCommand):
    """``hddpg serve --bundle B --json`` connected to ``connect`` (or listening on ``listen``)."""

    error = ServerStartError

    def __init__(self, bundle: str | Path, *, namespace: str = "", connect: list[str] | tuple[str, ...] = (),
                 listen: list[str] | tuple[str, ...] = (), extra_args: tuple[str, ...] = (),
                 log_path: str | Path | None = None) -> None:
        self.namespace = namespace
        endpoints = [a for e in connect for a in ("--connect", e)] + [a for e in listen for a in ("--listen", e)]
        super().__init__(["serve", "--bundle", str(bundle), "--namespace", namespace, "--json", *endpoints,
                          *extra_args], log_path=log_path)

    def __enter__(self) -> "ServerProcess":
        self.start()
        return self
