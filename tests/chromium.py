"""Headless Chromium for the browser tests: Debian's ``chromium`` driven by Playwright's Python
client (which never downloads a browser of its own). The tests skip when either is missing;
``.ci/run`` installs both."""

from __future__ import annotations

import contextlib
import shutil
import socket
import tempfile
from pathlib import Path
from urllib.parse import urlsplit

import pytest

REPO = Path(__file__).resolve().parent.parent
SCREENSHOTS = REPO / "build" / "screenshots"
EXECUTABLE = shutil.which("chromium") or "/usr/bin/chromium"
# no background traffic (updates, sync, safe browsing): on a closed network it is refused anyway
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--disable-dev-shm-usage"]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def require_browser():
    """Playwright's sync API; skips the test when Playwright or Debian's chromium is missing
    (called first by a fixture, so that nothing is built for a test that will skip)."""
    sync_api = pytest.importorskip("playwright.sync_api")
    if not Path(EXECUTABLE).is_file():
        pytest.skip("Debian's chromium is not installed (apt-get install chromium)")
    return sync_api


@contextlib.contextmanager
def browser():
    """A fresh headless Chromium (new empty profile), closed on exit."""
    sync_api = require_browser()
    with tempfile.TemporaryDirectory() as profile, sync_api.sync_playwright() as pw:
        context = pw.chromium.launch_persistent_context(profile, executable_path=EXECUTABLE, headless=True,
                                                        args=FLAGS, viewport={"width": 1280, "height": 900})
        try:
            yield context
        finally:
            context.close()


def block_other_hosts(context, allowed_host: str = "127.0.0.1") -> list[str]:
    """Abort every request to a host other than ``allowed_host``; the list collects their URLs."""
    outside = []

    def route(r):
        url = r.request.url
        parts = urlsplit(url)
        if parts.scheme in ("data", "blob", "about") or parts.hostname == allowed_host:
            r.continue_()
        else:
            outside.append(url)
            r.abort()

    context.route("**/*", route)
    return outside
