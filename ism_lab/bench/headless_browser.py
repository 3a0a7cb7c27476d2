"""Headless Chromium for the tools that drive real browsers (`ism-lab soak`,
`ism-lab bench dashboard`, the browser tests): Debian's /usr/bin/chromium through
Playwright, with software WebGL (SwiftShader), since these machines have no GPU.
Also what they all need around a live dashboard: a free local port, and polling."""

from __future__ import annotations

import shutil
import socket
import time
from pathlib import Path

from ism_lab.errors import UserError

CHROMIUM_ARGS = ["--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--no-sandbox"]


def chromium_path() -> str:
    return shutil.which("chromium") or "/usr/bin/chromium"


def require_playwright_and_chromium(tool: str) -> None:
    """A clear message, not an ImportError, when the browser side is missing."""
    try:
        import playwright.sync_api  # noqa: F401
    except ModuleNotFoundError:
        raise UserError(f"{tool} drives browsers: pip install playwright (or bash scripts/setup.sh --test)") from None
    if not Path(chromium_path()).exists():
        raise UserError(f"{tool} needs Chromium: apt-get install chromium")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_for(predicate, timeout: float = 60.0, every: float = 0.1, what: str = "condition"):
    """Poll until `predicate()` is truthy; return its value, or raise TimeoutError
    naming `what`."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = predicate()
        if value:
            return value
        time.sleep(every)
    raise TimeoutError(f"timed out after {timeout:.0f} s waiting for {what}")
