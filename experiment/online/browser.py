"""Headless Chromium (Debian's ``chromium`` package) driven by Playwright, for tests and the bench.

No browser is downloaded: Playwright launches the system's Chromium (``VRC_CHROMIUM`` or
/usr/bin/chromium) with the flags below, which keep it from reaching the network by itself.
"""
from __future__ import annotations

import os
import shutil
from contextlib import contextmanager
from pathlib import Path

from experiment.errors import SessionError

CHROMIUM_FLAGS: tuple[str, ...] = (
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
    "--disable-component-update", "--disable-sync", "--no-first-run", "--disable-quic",
)


def chromium_path() -> Path:
    """The Chromium executable: $VRC_CHROMIUM, /usr/bin/chromium or `chromium` on PATH."""
    cand = [os.environ.get("VRC_CHROMIUM"), "/usr/bin/chromium", shutil.which("chromium")]
    for c in cand:
        if c and Path(c).is_file():
            return Path(c)
    raise SessionError("Chromium not found: install Debian's package (apt-get install chromium; "
                       "scripts/setup.sh does it as root) or set VRC_CHROMIUM")


@contextmanager
def chromium(viewport: tuple[int, int] = (1280, 720)):
    """A Playwright browser context (``(browser, context)``) in headless Chromium."""
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        raise SessionError("Playwright for Python is missing: pip install playwright (the "
                           "project's test extra has it)") from None
    exe = chromium_path()
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=str(exe), args=list(CHROMIUM_FLAGS),
                                     headless=True)
        try:
            ctx = browser.new_context(viewport={"width": viewport[0], "height": viewport[1]})
            yield browser, ctx
        finally:
            browser.close()
