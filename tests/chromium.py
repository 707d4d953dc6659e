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
LOCAL_HOST = "127.0.0.1"
# no background traffic (updates, sync, safe browsing): on a closed network it is refused anyway;
# and no host but LOCAL_HOST resolves, so a page cannot load anything from another one
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--disable-dev-shm-usage", f"--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE {LOCAL_HOST}"]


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


def block_other_hosts(context) -> list[str]:
    """The URLs of the requests the context's pages make to a host other than LOCAL_HOST.

    The browser resolves no other host (FLAGS), so none of them loads. The requests are listened
    to, not routed: Playwright turns the HTTP cache off in a context with a route, and every page
    would then fetch MathJax or JupyterLab's scripts again.
    """
    outside = []

    def seen(request):
        parts = urlsplit(request.url)
        if parts.scheme not in ("data", "blob", "about") and parts.hostname != LOCAL_HOST:
            outside.append(request.url)

    context.on("request", seen)
    return outside
