"""The snippets of the docs run as written: the reset snippet against a real bridge, with a request
the bridge accepts and one it refuses."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

from sim_bridge.process import BridgeProcess

REPO = Path(__file__).resolve().parent.parent


def reset_snippet() -> str:
    """The Python of docs/usage.md's ``python - <<'EOF'`` block that resets the sim."""
    blocks = re.findall(r"python - <<'EOF'\n(.*?)\nEOF\n", (REPO / "docs" / "usage.md").read_text(), re.S)
    (snippet,) = [b for b in blocks if "sim/sim/reset" in b]
    return snippet


def run_snippet(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, timeout=60)


def test_the_reset_snippet_prints_the_reply_or_the_refusal(bridge: BridgeProcess):
    snippet = reset_snippet()
    endpoint, request = '"tcp/127.0.0.1:7447"', '{"scenario": 2, "seed": 1}'
    assert endpoint in snippet and request in snippet
    snippet = snippet.replace(endpoint, json.dumps(bridge.endpoint))
    ok = run_snippet(snippet)
    assert ok.returncode == 0, ok.stderr
    reply = json.loads(ok.stdout)
    assert reply["ok"] is True and reply["scenario"] == 2 and reply["seed"] == 1
    refused = run_snippet(snippet.replace(request, '{"scenario": 9}'))
    assert refused.returncode == 0, refused.stderr
    assert refused.stdout.startswith("refused:") and "'scenario' must be one of" in refused.stdout
