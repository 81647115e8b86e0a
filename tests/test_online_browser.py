"""The online session in a real browser: Debian's Chromium, headless, driven by Playwright.

A real stimulus set (the bundled logs, 320x180, 20 cycles; two sequences, so 8 clips) becomes a
site with 2 practice trials and a break every 4 main trials, served by the real `vrc online
serve` (a child process). One participant is run with real clicks and key presses from
Playwright, reloading the page in the middle; the data folder is then compared row by row with
the lab's trial order and the answers given. A second, simulated participant (?simulate=1,
x10) runs while the server is killed and started again. `vrc analyze` then reads both.
Every screen type is photographed (VRC_ONLINE_SCREENSHOTS=DIR keeps the pictures).
"""
from __future__ import annotations

import csv
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

import forkserver
from experiment import defaults as lab
from experiment.design import make_trials
from experiment.online.browser import chromium
from experiment.online.site import build_site
from experiment.responders import SimulatedParticipant
from experiment.stimset import load_stimulus_set
from stimset_fixture import make_stimulus_set

pytestmark = pytest.mark.slow
ROOT = Path(__file__).resolve().parents[1]
VRC = [sys.executable, "-m", "vrc"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Server:
    """`vrc online serve` as a child process (so that it can be killed for real)."""

    def __init__(self, site: Path, data: Path, port: int):
        self.site, self.data, self.port, self.proc = site, data, port, None

    def start(self):
        self.proc = subprocess.Popen(VRC + ["online", "serve", str(self.site), "--data", str(self.data),
                                            "--port", str(self.port)], cwd=ROOT,
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        deadline = time.time() + 30
        while time.time() < deadline:
            try:
                socket.create_connection(("127.0.0.1", self.port), timeout=0.5).close()
                return self
            except OSError:
                if self.proc.poll() is not None:
                    raise AssertionError(self.proc.stdout.read())
                time.sleep(0.1)
        raise AssertionError("the server did not start")

    def kill(self):
        self.proc.send_signal(signal.SIGKILL)
        self.proc.wait(10)

    def stop(self):
        if self.proc and self.proc.poll() is None:
            self.proc.terminate()
            self.proc.wait(10)

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}/"


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    base = tmp_path_factory.mktemp("online-browser")
    sset = make_stimulus_set(base / "set", frames=40, n_sequences=2)
    site = build_site(sset, base / "site", practice=2, break_every=4, log=lambda m: None)
    srv = Server(site, base / "data", _free_port()).start()
    yield {"base": base, "set": sset, "site": site, "server": srv}
    srv.stop()


def _rows(path: Path) -> list[dict]:
    if not path.is_file():
        return []
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def _screen(page) -> str:
    return page.evaluate("document.body.dataset.screen || ''")


def _wait_screen(page, kinds, timeout=30.0, not_id=None) -> str:
    """Wait until one of ``kinds`` is on screen (a new screen if ``not_id`` is given)."""
    deadline = time.time() + timeout
    while time.time() < deadline:
        scr = page.evaluate("window.VRC_SCREEN ? [window.VRC_SCREEN.kind, window.VRC_SCREEN.id] : ['', 0]")
        if scr[0] in kinds and scr[1] != not_id:
            return scr[0]
        time.sleep(0.03)
    raise AssertionError(f"waited for {kinds}, screen is {_screen(page)!r}: {page.inner_text('body')[:200]}")


def wait_js(page, expr: str, timeout: float = 30000) -> None:
    """Wait until ``expr`` is true in the page. Polled from here with page.evaluate (Playwright's
    wait_for_function evaluates strings in the page, which the site's CSP forbids: no eval)."""
    deadline = time.time() + timeout / 1000
    while not page.evaluate(expr):
        if time.time() > deadline:
            raise AssertionError(f"waited {timeout / 1000:g} s for {expr}")
        time.sleep(0.05)


def _screen_id(page) -> int:
    return page.evaluate("window.VRC_SCREEN ? window.VRC_SCREEN.id : 0")


class Shots:
    """One screenshot per screen type (kept in VRC_ONLINE_SCREENSHOTS if set)."""

    def __init__(self, folder: Path):
        self.folder = folder
        folder.mkdir(parents=True, exist_ok=True)
        self.keep = Path(os.environ["VRC_ONLINE_SCREENSHOTS"]) if os.environ.get("VRC_ONLINE_SCREENSHOTS") else None
        self.taken: set[str] = set()

    def __call__(self, page, kind: str) -> None:
        if kind in self.taken:
            return
        self.taken.add(kind)
        path = self.folder / f"online_{kind}.png"
        page.screenshot(path=str(path))
        if self.keep:
            self.keep.mkdir(parents=True, exist_ok=True)
            shutil.copy(path, self.keep / path.name)


def _enabled(page, selector: str, timeout=10.0) -> None:
    page.wait_for_selector(f"{selector}:not([disabled])", timeout=timeout * 1000)


def _answer_text_screen(page, kind, shots):
    shots(page, kind)
    _enabled(page, "#vrc-btn-continue")
    sid = _screen_id(page)
    page.keyboard.press("Space")
    wait_js(page, f"window.VRC_SCREEN.id !== {sid}")


def _grade(page, value: int, by_mouse: bool) -> tuple[int, str]:
    """Set a grade as a person does; returns (grade, device)."""
    if by_mouse:
        box = page.locator("#jspsych-html-slider-response-response").bounding_box()
        thumb = 16.0                       # Chromium's range thumb; the click moves it to the value
        x = box["x"] + thumb / 2 + (value - lab.GRADE_MIN) / (lab.GRADE_MAX - lab.GRADE_MIN) * (box["width"] - thumb)
        page.mouse.click(x, box["y"] + box["height"] / 2)
        got = int(page.evaluate("document.getElementById('jspsych-html-slider-response-response').value"))
        _enabled(page, "#jspsych-html-slider-response-next")
        page.click("#jspsych-html-slider-response-next")
        return got, "mouse"
    mid = (lab.GRADE_MIN + lab.GRADE_MAX) // 2
    page.keyboard.press("ArrowRight")      # the first arrow puts the marker mid-scale
    for _ in range(abs(value - mid)):
        page.keyboard.press("ArrowRight" if value > mid else "ArrowLeft")
    page.keyboard.press("Enter")
    return value, "keys"


def test_a_participant_with_real_clicks_and_keys_and_a_reload(study, tmp_path):
    srv, sset = study["server"], load_stimulus_set(study["set"])
    pid = "PW_01"
    trials, _ = make_trials(sset, pid, lab.EXPERIMENT_SEED, 2)
    folder = srv.data / pid
    shots = Shots(tmp_path / "shots")
    given: dict[int, dict] = {}
    with chromium((1280, 720)) as (_browser, ctx):
        page = ctx.new_page()
        page.goto(srv.url)                                   # no ID, a bad ID: said, nothing starts
        _wait_screen(page, ["error"])
        assert "lacks the participant ID" in page.inner_text("body")
        page.goto(srv.url + "?participant=a%20b")
        _wait_screen(page, ["error"])
        assert 'ID "a b" cannot be used' in page.inner_text("body")
        shots(page, "error")
        page.goto(srv.url + f"?participant={pid}")
        shots(page, "browser_check")
        _wait_screen(page, ["fullscreen"])
        shots(page, "fullscreen")
        page.click("#jspsych-fullscreen-btn")
        _wait_screen(page, ["instructions"])
        _answer_text_screen(page, "instructions", shots)
        k = 0
        reloaded = False
        while k < len(trials):
            t = trials[k]
            kind = _wait_screen(page, ["ready", "practice_done", "break", "resume"], timeout=60)
            if kind != "ready":
                _answer_text_screen(page, kind, shots)
                continue
            shots(page, "ready")
            _wait_screen(page, ["clip"], timeout=60)
            page.wait_for_timeout(300)
            shots(page, "clip")
            reviews = 1 if k in (0, 4) else 0          # watch again, by key and by click
            for r in range(reviews + 1):
                _wait_screen(page, ["review"], timeout=60)
                shots(page, "review")
                sid = _screen_id(page)
                if r < reviews:
                    page.keyboard.press("r") if k == 0 else page.click("#vrc-btn-again")
                    _wait_screen(page, ["clip"], not_id=sid, timeout=60)
                else:
                    page.click("#vrc-btn-continue") if k % 2 else page.keyboard.press("Space")
            _wait_screen(page, ["choice"])
            shots(page, "choice")
            choice = "A" if k % 3 else "B"
            if k % 2:
                page.keyboard.press(choice.lower())
            else:
                page.click(f"#vrc-team-{choice}")
            _wait_screen(page, ["grade_a"])
            shots(page, "grade_a")
            ga, dev_a = _grade(page, (3 + 2 * k) % 13, by_mouse=k % 2 == 0)
            _wait_screen(page, ["grade_b"])
            gb, dev_b = _grade(page, (11 - k) % 13, by_mouse=k % 3 == 0)
            given[t.trial] = {"choice": choice, "grade_a": str(ga), "grade_b": str(gb),
                              "reviews": str(reviews), "device_choice": "keys" if k % 2 else "mouse",
                              "device_grade_a": dev_a, "device_grade_b": dev_b}
            k += 1
            if k == 5 and not reloaded:
                # reload in the middle of the session, once trial 5 is confirmed
                deadline = time.time() + 20
                while len(_rows(folder / "trials.csv")) < 5 and time.time() < deadline:
                    time.sleep(0.1)
                page.reload()
                reloaded = True
                assert _wait_screen(page, ["fullscreen"]) == "fullscreen"
                page.click("#jspsych-fullscreen-btn")
                assert _wait_screen(page, ["resume"]) == "resume"
                assert "6 of 10" in page.inner_text("body")
        _wait_screen(page, ["debrief_intro"])
        _answer_text_screen(page, "debrief_intro", shots)
        for qid, text in (("debrief_1", "Team B passed more."), ("debrief_2", "Kicks looked different.")):
            _wait_screen(page, [qid])
            shots(page, "debrief")
            page.fill("#input-0", text)
            page.keyboard.press("Enter")
        _wait_screen(page, ["end"])
        _answer_text_screen(page, "end", shots)
        _wait_screen(page, ["finished"], timeout=30)
        wait_js(page, "document.getElementById('vrc-status').textContent === 'saved'", timeout=20000)
        left = page.evaluate(f"JSON.parse(localStorage.getItem(Object.keys(localStorage)[0])).pending")
    assert left == {}                                      # everything confirmed by the server
    rows = _rows(folder / "trials.csv")
    assert [int(r["trial"]) for r in rows] == [t.trial for t in trials]      # each once, in order
    for r, t in zip(rows, trials):                         # row by row against the lab's order
        assert (r["participant"], r["phase"], r["phase_trial"], r["sequence_id"], r["condition"],
                r["team_a"], r["team_b"], r["rank_a"], r["rank_b"], r["stimulus_file"],
                r["stimulus_sha256"], r["frames_expected"]) == (
                    pid, t.phase, str(t.phase_trial), t.sequence_id, t.condition, t.team_a, t.team_b,
                    str(t.rank_a), str(t.rank_b), t.file, t.sha256, str(t.frames))
        assert {k: r[k] for k in given[t.trial]} == given[t.trial], t.trial
        assert r["source"] == "online" and r["simulated"] == "0" and r["speed"] == "1.0"
        assert r["run"] == ("1" if t.trial <= 5 else "2")
        assert 0 < int(r["frames_shown"]) <= t.frames and "HeadlessChrome" in r["user_agent"]
        assert float(r["refresh_estimate_hz"]) > 0 and r["screen"] and r["clip_start_latency_ms"]
    frames = _rows(folder / "frames.csv")
    assert {(f["trial"], f["viewing"]) for f in frames} >= {("1", "0"), ("1", "1"), ("10", "0")}
    info = json.loads((folder / "session.json").read_text())
    assert info["status"] == "complete" and len(info["runs"]) == 2 and info["source"] == "online"
    assert [a["answer"] for a in json.loads((folder / "debrief.json").read_text())["answers"]] == [
        "Team B passed more.", "Kicks looked different."]
    assert shots.taken >= {"browser_check", "fullscreen", "instructions", "ready", "clip", "review",
                           "choice", "grade_a", "practice_done", "break", "resume", "debrief", "end"}


def test_a_killed_server_loses_no_confirmed_trial_and_analyze_reads_it(study, tmp_path):
    srv, sset = study["server"], load_stimulus_set(study["set"])
    pid = "SIMK"
    trials, _ = make_trials(sset, pid, lab.EXPERIMENT_SEED, 2)
    path = srv.data / pid / "trials.csv"
    with chromium((640, 360)) as (_browser, ctx):
        page = ctx.new_page()
        page.goto(srv.url + f"?PROLIFIC_PID={pid}&STUDY_ID=st1&SESSION_ID=se1&simulate=1&speed=10")
        deadline = time.time() + 60
        while len(_rows(path)) < 3 and time.time() < deadline:
            time.sleep(0.02)
        srv.kill()
        before = _rows(path)
        assert len(before) >= 3
        # the page goes on; its trials wait in localStorage while the server is down
        wait_js(page, "(() => { const k = Object.keys(localStorage)[0]; return k && "
                               "Object.keys(JSON.parse(localStorage.getItem(k)).pending).length > 0; })()",
                               timeout=30000)
        srv.start()
        _wait_screen(page, ["finished"], timeout=90)
        wait_js(page, "document.getElementById('vrc-status').textContent === 'saved'", timeout=30000)
    after = _rows(path)
    assert after[:len(before)] == before                    # nothing confirmed was lost or changed
    assert [int(r["trial"]) for r in after] == [t.trial for t in trials]
    sim = SimulatedParticipant(lab.SIM_SEED, sset.n_teams)   # the lab's simulated participant
    for r, t in zip(after, trials):
        a = sim.answers(t)
        assert (r["sequence_id"], r["condition"]) == (t.sequence_id, t.condition)
        assert (r["choice"], r["grade_a"], r["grade_b"], r["reviews"], r["device_choice"],
                r["device_grade_a"], r["device_grade_b"]) == (
                    a.choice, str(a.grade_a), str(a.grade_b), str(a.reviews), a.choice_device,
                    *a.grade_devices), t.trial
        assert r["simulated"] == "1" and r["speed"] == "10.0"
    info = json.loads((srv.data / pid / "session.json").read_text())
    assert info["status"] == "complete" and info["runs"][0]["participant_source"] == "PROLIFIC_PID"
    assert info["runs"][0]["prolific"] == {"PROLIFIC_PID": pid, "STUDY_ID": "st1", "SESSION_ID": "se1"}
    # the analysis reads online and lab data alike: both online participants beside four
    # simulated lab observers (`vrc simulate`, the lab's trials.csv)
    data = tmp_path / "data"
    shutil.copytree(srv.data, data)
    sim_lab = forkserver.run(VRC + ["simulate", str(data), "--participants", "4", "--stimuli",
                                    str(study["set"])], cwd=ROOT, capture_output=True, text=True,
                             timeout=120)
    assert sim_lab.returncode == 0, sim_lab.stderr
    out = forkserver.run(VRC + ["analyze", str(data), "--stimuli", str(study["set"]),
                                "--out", str(tmp_path / "report")], cwd=ROOT, capture_output=True,
                         text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert "data sources: 4 lab session(s), 2 online session(s)" in out.stdout
    assert "4 lab session(s), 2 online session(s)" in (tmp_path / "report" / "report.md").read_text()
    res = json.loads((tmp_path / "report" / "results.json").read_text())
    assert res["n_participants"] == 6 and {"PW_01", "SIMK"} <= set(res["participants_anova"])
