"""HTTPS as a lab deploys it: Debian's caddy in front of `vrc online serve`, its internal CA.

The Caddyfile is docs/online.md's (ports and folders filled in). Caddy's root certificate is
trusted the way a participant's system trusts a CA: in the NSS database of a fresh HOME
(certutil), which Chromium reads; httpx checks the chain against the same root. A simulated
participant runs a whole session through https://; a second browser with the same ID is told
that the session is open elsewhere and goes on after `vrc online release`; a second tab of
the first browser waits until the first tab is closed; a clip played and replayed from its URL
is fetched with Range requests (a 206 in the server's log).
"""
from __future__ import annotations

import csv
import json
import os
import shutil
import socket
import ssl
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest

from experiment.online.browser import CHROMIUM_FLAGS, chromium_path
from experiment.online.site import build_site
from stimset_fixture import make_stimulus_set

pytestmark = pytest.mark.slow
ROOT = Path(__file__).resolve().parents[1]
VRC = [sys.executable, "-m", "vrc"]

CADDYFILE = """\
{{
	admin off
	skip_install_trust
	storage file_system {storage}
	auto_https disable_redirects
}}
https://localhost:{https_port} {{
	tls internal
	reverse_proxy 127.0.0.1:{port}
}}
"""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait(cond, timeout: float, what: str):
    deadline = time.time() + timeout
    while time.time() < deadline:
        got = cond()
        if got:
            return got
        time.sleep(0.1)
    raise AssertionError(f"waited {timeout:g} s for {what}")


def _listening(port: int) -> bool:
    try:
        socket.create_connection(("127.0.0.1", port), timeout=0.5).close()
        return True
    except OSError:
        return False


@pytest.fixture(scope="module")
def deployment(tmp_path_factory):
    if shutil.which("caddy") is None or shutil.which("certutil") is None:
        pytest.skip("needs Debian's caddy and libnss3-tools (scripts/setup.sh installs them for "
                    "the tests)")
    base = tmp_path_factory.mktemp("online-https")
    sset = make_stimulus_set(base / "set", frames=40, n_sequences=2)
    site = build_site(sset, base / "site", practice=1, break_every=0, log=lambda m: None)
    port, https_port = _free_port(), _free_port()
    log = open(base / "serve.log", "w")
    serve = subprocess.Popen(VRC + ["online", "serve", str(site), "--data", str(base / "data"),
                                    "--port", str(port), "--verbose"], cwd=ROOT, stdout=log,
                             stderr=subprocess.STDOUT)
    (base / "Caddyfile").write_text(CADDYFILE.format(storage=base / "caddy", port=port,
                                                     https_port=https_port))
    caddy = subprocess.Popen(["caddy", "run", "--config", str(base / "Caddyfile"), "--adapter",
                              "caddyfile"], cwd=base, stdout=open(base / "caddy.log", "w"),
                             stderr=subprocess.STDOUT,
                             env=dict(os.environ, HOME=str(base), XDG_DATA_HOME=str(base / "xdg")))
    try:
        _wait(lambda: _listening(port) and _listening(https_port), 60, "the server and caddy")
        root = base / "caddy" / "pki" / "authorities" / "local" / "root.crt"
        _wait(root.is_file, 30, "caddy's root certificate")
        home = base / "home"                       # the participant's system: trusts the CA
        (home / ".pki" / "nssdb").mkdir(parents=True)
        nss = f"sql:{home / '.pki' / 'nssdb'}"
        subprocess.run(["certutil", "-d", nss, "-N", "--empty-password"], check=True)
        subprocess.run(["certutil", "-d", nss, "-A", "-t", "C,,", "-n", "caddy-local", "-i",
                        str(root)], check=True)
        url = f"https://localhost:{https_port}/"
        _wait(lambda: _ok(url, root), 30, "https://")
        yield {"base": base, "site": site, "data": base / "data", "url": url, "root": root,
               "home": home, "serve_log": base / "serve.log", "set": sset}
    finally:
        caddy.terminate()
        serve.terminate()
        caddy.wait(30)
        serve.wait(30)
        log.close()


def _ok(url: str, root: Path) -> bool:
    try:
        return httpx.get(url, verify=ssl.create_default_context(cafile=str(root)), timeout=5).status_code == 200
    except httpx.HTTPError:
        return False


def _browser(pw, home: Path):
    return pw.chromium.launch(executable_path=str(chromium_path()), args=list(CHROMIUM_FLAGS),
                              headless=True, env=dict(os.environ, HOME=str(home)))


def _screen(page) -> str:
    return page.evaluate("window.VRC_SCREEN ? window.VRC_SCREEN.kind : ''")


def test_the_chain_verifies_against_caddys_ca_and_headers_pass_the_proxy(deployment):
    r = httpx.get(deployment["url"], verify=ssl.create_default_context(cafile=str(deployment["root"])))
    assert r.status_code == 200 and r.url.scheme == "https"
    assert r.headers["content-security-policy"].startswith("default-src 'self'")
    assert r.headers["x-content-type-options"] == "nosniff"
    with pytest.raises(httpx.ConnectError):                       # not without the CA
        httpx.get(deployment["url"])


def test_a_whole_session_through_https_a_second_browser_and_a_replayed_clip(deployment):
    from playwright.sync_api import sync_playwright
    url, data = deployment["url"], deployment["data"]
    pid = "HTTPS_1"
    with sync_playwright() as pw:
        browser = _browser(pw, deployment["home"])
        try:
            ctx = browser.new_context(viewport={"width": 640, "height": 360})
            page = ctx.new_page()
            page.goto(url + f"?participant={pid}&simulate=1&speed=10")
            _wait(lambda: _screen(page) == "finished", 180, "the end of the session")
            _wait(lambda: page.evaluate("document.getElementById('vrc-status').textContent") == "saved",
                  30, "saved")
            info = json.loads((data / pid / "session.json").read_text())
            with open(data / pid / "trials.csv", newline="") as fh:
                rows = list(csv.DictReader(fh))
            assert info["status"] == "complete" and len(rows) == info["n_trials"] == 9
            assert page.evaluate("location.protocol") == "https:"
            # a second tab of this browser (the same secret): waits until the first is closed
            tab2 = ctx.new_page()
            tab2.goto(url + f"?participant={pid}")
            _wait(lambda: _screen(tab2) == "open_other_tab", 30, "'open in another tab'")
            assert "another tab" in tab2.inner_text("body")
            # a clip from its URL, played and replayed: Range requests, 206
            clip = rows[0]["stimulus_file"]
            page.evaluate("""(src) => new Promise((resolve, reject) => {
                const v = document.createElement('video');
                v.muted = true; v.src = src; let plays = 0;
                v.onended = () => { plays += 1; if (plays === 2) resolve(); else { v.currentTime = 0; v.play(); } };
                v.onerror = () => reject(new Error('video error'));
                document.body.appendChild(v); v.play();
            })""", "stimuli/" + clip + "?replay=1")     # not from the cache: fetched
            page.close()
            _wait(lambda: _screen(tab2) not in ("open_other_tab", ""), 30, "the second tab to go on")
            # another browser (its own storage: no secret) with the same ID
            other = browser.new_context(viewport={"width": 640, "height": 360})
            page2 = other.new_page()
            page2.goto(url + f"?participant={pid}")
            _wait(lambda: _screen(page2) == "open_elsewhere", 30, "'open elsewhere'")
            assert "open in another browser" in page2.inner_text("body")
            time.sleep(3)
            assert _screen(page2) == "open_elsewhere"              # until released
            out = subprocess.run(VRC + ["online", "release", "--data", str(data), pid], cwd=ROOT,
                                 capture_output=True, text=True, timeout=60)
            assert out.returncode == 0, out.stderr
            _wait(lambda: _screen(page2) not in ("open_elsewhere", ""), 30, "the page to go on")
            _wait(lambda: page2.evaluate(
                "(() => { const k = Object.keys(localStorage)[0]; return !!(k && "
                "JSON.parse(localStorage.getItem(k)).secret); })()"), 60, "its secret")
        finally:
            browser.close()
    info = json.loads((data / pid / "session.json").read_text())
    assert len(info["releases"]) == 1 and info["owner"]["secret_sha256"]
    log = deployment["serve_log"].read_text()
    assert f'"GET /stimuli/{clip} HTTP/1.1" 206' in log
