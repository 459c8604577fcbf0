"""Shared fixtures: the command line binary, to compare outputs with."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[2]
MODELS = ROOT / "examples" / "models"


def cli_path() -> Path | None:
    p = os.environ.get("NONHOLONOMIC_CLI")
    if p:
        return Path(p)
    for prof in ("release", "debug"):
        c = ROOT / "target" / prof / "nonholonomic"
        if c.exists():
            return c
    return None


#: Set by scripts/test (and so by .ci/run): what the tests would skip is required.
REQUIRED = os.environ.get("NONHOLONOMIC_REQUIRE_OPTIONAL") == "1"


def optional(module: str, reason: str) -> Any:
    """Import an optional dependency, or skip with ``reason`` (fail under
    NONHOLONOMIC_REQUIRE_OPTIONAL=1)."""
    if REQUIRED:
        import importlib

        return importlib.import_module(module)
    return pytest.importorskip(module, reason=reason)


@pytest.fixture(scope="session")
def cli():
    """Run the CLI: ``cli("plan", "--json", ...)`` → (rc, parsed JSON or None, stderr)."""
    path = cli_path()
    if path is None:
        msg = "the CLI binary is not built (cargo build --release -p nonholonomic-cli; or set NONHOLONOMIC_CLI)"
        if REQUIRED:
            pytest.fail(msg)
        pytest.skip(msg)

    def run(*args: str, json_out: bool = True) -> tuple[int, Any, str]:
        p = subprocess.run([str(path), *args], capture_output=True, text=True, cwd=ROOT)
        out = json.loads(p.stdout) if (json_out and p.returncode != 2 and p.stdout.strip()) else None
        return p.returncode, out, p.stderr.strip()

    return run


TIMING_KEYS = {"wall_time_s"}


def strip_timing(v: Any) -> Any:
    """The outcome without its wall times (they differ from run to run)."""
    if isinstance(v, dict):
        return {k: strip_timing(x) for k, x in v.items() if k not in TIMING_KEYS and "wall_time" not in k}
    if isinstance(v, list):
        return [strip_timing(x) for x in v]
    return v


def cli_message(stderr: str) -> str:
    """The CLI's one-line error with flags written as keyword arguments."""
    import re

    line = stderr.strip().splitlines()[-1]
    line = line.removeprefix("error: ")
    return re.sub(r"(^|(?<=[\s(]))--([a-z][a-z0-9-]*)", lambda m: m.group(2).replace("-", "_"), line)
