"""2ifc and yesno studies online, end to end: a real stimulus set of three detail levels built
by `vrc stimuli build --study` from the bundled logs, the site, the real `vrc online serve`,
Debian's Chromium (headless, Playwright) running the simulated observer through the page
(?simulate=1&observer=weibull:...), a reload in the middle, and `vrc analyze` on the data.

The stored rows must be exactly what the lab's Python procedure picks for the lab's simulated
observer's answers (experiment.procedures, experiment.responders): so the page's procedure, its
rebuilding after the reload and the observer are the lab's.
"""
from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest

import forkserver
from experiment import defaults as lab
from experiment.design import participant_seed
from experiment.online.browser import chromium
from experiment.online.site import build_site
from experiment.online.tasks import TaskDesign, response_of
from experiment.procedures import make_procedure, parse_observer
from experiment.responders import SimulatedParticipant
from experiment.stimset import load_stimulus_set
from test_online_browser import Server, _free_port, _rows, _wait_screen

pytestmark = pytest.mark.slow
ROOT = Path(__file__).resolve().parents[1]
OBSERVER = "weibull:threshold=0.6,slope=3,lapse=0.02"
_LEVELS = "".join(f'[[conditions]]\nname = "d{int(x * 100)}"\nrun = true\nkick = true\n'
                  f'detail = {x}\n' for x in (0.0, 0.5, 1.0))
TASK_2IFC = ('[task]\nkind = "2ifc"\nreference = 1.0\nblank_ms = 100\nconfidence = true\n'
             '[procedure]\nkind = "staircase"\naxis = "detail"\nlevels = [0.0, 0.5]\ntrials = 6\n'
             'n_down = 2\n')
TASK_YESNO = ('[task]\nkind = "yesno"\n[procedure]\nkind = "constant"\naxis = "detail"\n'
              'levels = [0.0, 0.5, 1.0]\nrepeats = 1\n')


def _study(path: Path, task: str) -> Path:
    path.write_text(f'[study]\nname = "online-tasks"\n[sequences]\ncycles = 20\n[render]\n'
                    f'resolution = "160x90"\nantialias = "none"\n{_LEVELS}[session]\n'
                    f'practice = 1\nbreak_every = 4\n{task}', encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    base = tmp_path_factory.mktemp("online-tasks")
    logs = sorted(str(p) for p in (ROOT / "data" / "logs").glob("*.rcg.gz"))
    res = subprocess.run([sys.executable, "-m", "vrc", "stimuli", "build", "--study",
                          str(_study(base / "2ifc.toml", TASK_2IFC)), *logs, "--out",
                          str(base / "set"), "--jobs", "1", "--no-progress"],
                         cwd=ROOT, capture_output=True, text=True, timeout=900)
    assert res.returncode == 0, res.stderr[-2000:]
    return base


def _run_page(srv: Server, pid: str, reload_after: int | None = None) -> None:
    """The simulated observer through the page; a reload once ``reload_after`` rows are stored."""
    path = srv.data / pid / "trials.csv"
    errors: list[str] = []
    with chromium((640, 360)) as (_browser, ctx):
        page = ctx.new_page()
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(srv.url + f"?participant={pid}&simulate=1&speed=10&observer={OBSERVER}")
        if reload_after is not None:
            _wait_screen(page, ["ready", "clip", "answer", "confidence", "blank", "break"])
            import time
            deadline = time.time() + 120
            while len(_rows(path)) < reload_after and time.time() < deadline:
                time.sleep(0.05)
            assert len(_rows(path)) >= reload_after
            page.reload()
        _wait_screen(page, ["finished"], timeout=300)
    assert not errors, errors


def _lab_rows(sset, study: dict, pid: str) -> list[dict]:
    """What the lab's session shows and stores for ``pid`` answered by the lab's simulated
    observer: its practice, then the Python procedure's trials with their answers."""
    d = TaskDesign(sset, study, lab.EXPERIMENT_SEED, 1)
    sim = SimulatedParticipant(lab.SIM_SEED, sset.n_teams, observer=parse_observer(OBSERVER, d.kind))
    points = int(d.task["confidence_points"]) if d.task["confidence"] else 0
    out = []

    def answer(n, level, interval):
        a, device, conf = sim.task_answer(SimpleNamespace(trial=n), d.kind,
                                          abs(d.task["reference"] - level), interval, points)
        return {"trial": str(n), "answer": a, "device_answer": device,
                "confidence": "" if conf is None else str(conf),
                "response": str(response_of(d.kind, a, interval))}

    for t in d.practice_trials(pid):
        out.append({**answer(t["trial"], t["intensity"], t["test_interval"]), "phase": "practice",
                    "sequence_id": t["sequence_id"], "condition": t["condition"],
                    "intensity": repr(float(t["intensity"])), "procedure": "", "estimate": ""})
    proc = make_procedure(d.study, d.sequences, lab.EXPERIMENT_SEED, pid)
    while (p := proc.next_trial()) is not None:
        a = answer(len(out) + 1, p.level, p.test_interval)
        proc.add_response(int(a["response"]))
        f = proc.row_fields(p, int(a["response"]))
        out.append({**a, "phase": "main", "sequence_id": p.sequence_id, "condition": p.condition,
                    "intensity": f["intensity"], "procedure": f["procedure"],
                    "estimate": f["estimate"]})
    return out


def _check_rows(rows: list[dict], want: list[dict]) -> None:
    assert len(rows) == len(want)
    for r, w in zip(rows, want):
        assert {k: r[k] for k in w} == w, f"trial {w['trial']}"
        assert r["source"] == "online" and r["simulated"] == "1"


def _analyze(data: Path, sset: Path, out: Path) -> dict:
    res = forkserver.run([sys.executable, "-m", "vrc", "analyze", str(data), "--stimuli", str(sset),
                          "--out", str(out)], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-2000:]
    return json.loads((out / "results.json").read_text())


def test_2ifc_staircase_online_with_a_reload(built, tmp_path):
    site = build_site(built / "set", tmp_path / "site", log=lambda m: None)
    srv = Server(site, tmp_path / "data", _free_port()).start()
    try:
        _run_page(srv, "SIMT", reload_after=5)
    finally:
        srv.stop()
    sset = load_stimulus_set(built / "set")
    rows = _rows(tmp_path / "data" / "SIMT" / "trials.csv")
    want = _lab_rows(sset, sset.study, "SIMT")
    assert {w["response"] for w in want[1:]} == {"0", "1"}      # the staircase went both ways
    _check_rows(rows, want)
    assert all(r["test_interval"] in ("1", "2") and r["rt_confidence_s"] for r in rows)
    frames = _rows(tmp_path / "data" / "SIMT" / "frames.csv")
    assert {(f["trial"], f["viewing"]) for f in frames} >= {("2", "0"), ("2", "1")}  # two clips
    info = json.loads((tmp_path / "data" / "SIMT" / "session.json").read_text())
    assert info["status"] == "complete" and len(info["runs"]) == 2
    assert info["runs"][1]["first_trial"] > 5
    assert info["procedure"]["kind"] == "staircase"
    res = _analyze(tmp_path / "data", built / "set", tmp_path / "report")
    fit = res["psychometric"]["SIMT"]["d0"]
    assert fit["n_trials"] == len(rows) - 1 and "threshold" in fit


def test_yesno_constant_online_gives_signal_detection(built, tmp_path):
    study = _study(tmp_path / "yesno.toml", TASK_YESNO)
    site = build_site(built / "set", tmp_path / "site", study=study, log=lambda m: None)
    srv = Server(site, tmp_path / "data", _free_port()).start()
    try:
        _run_page(srv, "SIMY")
    finally:
        srv.stop()
    sset = load_stimulus_set(built / "set")
    cfg = json.loads((site / "site.json").read_text())
    rows = _rows(tmp_path / "data" / "SIMY" / "trials.csv")
    want = _lab_rows(sset, cfg["study"], "SIMY")
    assert len(want) == 1 + 3 * 12
    _check_rows(rows, want)
    res = _analyze(tmp_path / "data", built / "set", tmp_path / "report")
    sdt = res["sdt"]["SIMY"]["d0"]
    assert {"hits", "false_alarms", "d_prime", "c"} <= set(sdt)


def test_2ifc_quest_plus_online_with_a_reload(built, tmp_path):
    task = ('[task]\nkind = "2ifc"\nreference = 1.0\nblank_ms = 0\n[procedure]\n'
            'kind = "quest_plus"\naxis = "detail"\nlevels = [0.0, 0.5]\ntrials = 10\n')
    site = build_site(built / "set", tmp_path / "site", study=_study(tmp_path / "qp.toml", task),
                      log=lambda m: None)
    srv = Server(site, tmp_path / "data", _free_port()).start()
    try:
        _run_page(srv, "SIMQ", reload_after=4)
    finally:
        srv.stop()
    cfg = json.loads((site / "site.json").read_text())
    rows = _rows(tmp_path / "data" / "SIMQ" / "trials.csv")
    want = _lab_rows(load_stimulus_set(built / "set"), cfg["study"], "SIMQ")
    assert len(want) == 11 and {w["intensity"] for w in want[1:]} == {"0.0", "0.5"}
    _check_rows(rows, want)
    assert all(r["estimate"] for r in rows[1:])        # QUEST+'s running estimate, Python's


def test_practice_is_the_lab_sessions(built):
    """The server's practice trials (experiment.procedures.practice_picks) are the rows the
    lab's session (experiment/session.py) draws: same clips, levels and intervals."""
    from experiment import session as lab_session
    sset = load_stimulus_set(built / "set")
    cfg = lab_session.SessionConfig(stimuli=built / "set", participant="x", simulate=True)
    plan = lab_session._task_plan(sset, sset.study, cfg)
    d = TaskDesign(sset, sset.study, lab.EXPERIMENT_SEED, 7)
    for pid in ("P01", "x", "SIMT", "Z" * 64):
        lab_trials = lab_session._task_practice(plan, sset, participant_seed(lab.EXPERIMENT_SEED,
                                                                             pid), 7)
        assert d.practice_trials(pid) == lab_trials


def _post(sink, kind, body, secret=None):
    from experiment.online.records import PostError
    try:
        return sink.handle(kind, body, secret)
    except PostError as exc:
        return {"status": exc.status, "error": exc.message}


def test_the_server_refuses_a_trial_the_procedure_would_not_pick(built, tmp_path):
    """DataSink (the server's data layer) on a task study: the page's practice order, the
    procedure's trial, a post again (same answers: confirmed; others: refused) and a restarted
    server that goes on with the procedure rebuilt from the rows."""
    from experiment.online.records import DataSink
    site = build_site(built / "set", tmp_path / "site", log=lambda m: None)
    sink = DataSink(site, tmp_path / "data", log=lambda m: None)
    pid, d = "P7", sink.design
    base = {"participant": pid, "run": 1, "speed": 1, "start_utc": "", "lang": "en",
            "participant_seed": str(participant_seed(lab.EXPERIMENT_SEED, pid)),
            "manifest_sha256": sink.sset.manifest_sha256, "user_agent": "", "screen": "",
            "window": "", "refresh_estimate_hz": 60, "participant_source": "participant"}
    bad = _post(sink, "session", {**base, "trial_order": sink.page_order(pid)[::-1] + [[9]]})
    assert bad["status"] == 409 and "trial order" in bad["error"]
    secret = _post(sink, "session", {**base, "trial_order": sink.page_order(pid)})["secret"]
    proc = make_procedure(d.study, d.sequences, lab.EXPERIMENT_SEED, pid)

    def trial(n, phase, k, seq, cond, level, interval, answer):
        return {**base, "trial": n, "phase": phase, "phase_trial": k, "sequence_id": seq,
                "condition": cond, "intensity": level, "test_interval": interval,
                "answer": answer, "rt_answer_s": 0.5, "device_answer": "keys", "confidence": 2,
                "rt_confidence_s": 0.4, "frames_shown": 40, "flips": 120, "presented_frames": 40,
                "clip_onset_s": 1, "clip_onset_utc": "", "clip_duration_s": 2, "simulated": 0,
                "clip_start_latency_ms": 20, "longest_gap_ms": 50, "max_flip_interval_ms": 17,
                "trial_start_utc": "", "trial_end_utc": "", "interruptions": 0,
                "video_error": "", "frames": []}
    p0 = d.practice_trials(pid)[0]
    body = trial(1, "practice", 1, p0["sequence_id"], p0["condition"], p0["intensity"],
                 p0["test_interval"], "1")
    assert _post(sink, "trial", body, secret) == {"ok": True, "trial": 1}
    assert _post(sink, "trial", body, secret)["duplicate"]
    assert _post(sink, "trial", {**body, "answer": "2"}, secret)["status"] == 409
    want = [str(response_of("2ifc", "1", p0["test_interval"]))]
    estimates = []
    for k in range(1, 4):
        if k == 3:              # the server restarts: the procedure is rebuilt from the rows
            sink = DataSink(site, tmp_path / "data", log=lambda m: None)
        p = proc.next_trial()
        body = trial(1 + k, "main", k, p.sequence_id, p.condition, p.level, p.test_interval,
                     str(3 - p.test_interval) if k != 2 else str(p.test_interval))
        other = 0.5 if p.level == 0.0 else 0.0
        wrong = _post(sink, "trial", {**body, "intensity": other}, secret)
        assert wrong["status"] == 409 and "'intensity'" in wrong["error"]
        assert _post(sink, "trial", {**body, "confidence": None}, secret)["status"] == 400
        assert _post(sink, "trial", body, secret) == {"ok": True, "trial": 1 + k}
        proc.add_response(int(k != 2))
        want.append(str(int(k != 2)))
        estimates.append(proc.row_fields(p, int(k != 2))["estimate"])
    rows = _rows(tmp_path / "data" / pid / "trials.csv")
    assert [r["response"] for r in rows] == want
    assert [r["estimate"] for r in rows[1:]] == estimates
    assert [r["stair_id"] for r in rows] == ["", "d0", "d0", "d0"]
    state = sink.state(pid, secret)
    assert [str(r["response"]) for r in state["rows"]] == want
