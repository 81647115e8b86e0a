"""The data server: posts -> DATA/<participant>/ in the lab's format; refusals with a reason.

A real site (built from a synthetic set in the lab's format) behind the real HTTP server on a
free port of 127.0.0.1; posts are what the page sends (no browser needed here).
"""
from __future__ import annotations

import csv
import http.client
import json

import pytest

from experiment import defaults as lab
from experiment.design import make_trials
from experiment.errors import SessionError
from experiment.online import defaults
from experiment.online.records import DataSink
from experiment.online.site import build_site, colour_name, load_texts
from experiment.store import FRAME_COLUMNS, TRIAL_COLUMNS
from stimset_fixture import make_synthetic_set


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    base = tmp_path_factory.mktemp("online")
    sset = make_synthetic_set(base / "set", frames=8, resolution=(32, 18), n_sequences=2)
    return build_site(sset, base / "site", practice=2, jatos=True, log=lambda m: None)


SECRETS: dict[tuple[str, str], str] = {}        # (data folder, participant) -> the session's secret


def _post(srv, kind, body, raw=None, headers=None, secret=True):
    """A post as the page sends it: with the session's secret (from its first session post)
    unless ``secret`` is False or another secret (str); answers without ``secret``."""
    conn = http.client.HTTPConnection(*srv.server_address[:2], timeout=10)
    data = raw if raw is not None else json.dumps(body).encode()
    headers = dict(headers or {"Content-Type": "application/json"})
    key = (str(srv.sink.data_dir), (body or {}).get("participant") if isinstance(body, dict) else None)
    if isinstance(secret, str):
        headers[defaults.SECRET_HEADER] = secret
    elif secret and key in SECRETS:
        headers[defaults.SECRET_HEADER] = SECRETS[key]
    conn.request("POST", f"/api/{kind}", body=data, headers=headers)
    res = conn.getresponse()
    out = json.loads(res.read() or b"{}")
    conn.close()
    if "secret" in out:
        SECRETS[key] = out.pop("secret")
    return res.status, out


def _session(srv, pid):
    trials, seed = srv.sink.order(pid)
    return {"participant": pid, "run": 1, "participant_seed": str(seed),
            "manifest_sha256": srv.sink.sset.manifest_sha256, "speed": 1, "lang": "en",
            "start_utc": "2026-01-01T00:00:00Z", "user_agent": "test", "screen": "1280x720@1",
            "window": "1280x720", "refresh_estimate_hz": 60, "participant_source": "participant",
            "trial_order": [[t.trial, t.phase, t.sequence_id, t.condition] for t in trials]}


def _trial(srv, pid, n, **over):
    t = srv.sink.order(pid)[0][n - 1]
    body = {"participant": pid, "run": 1, "trial": n, "phase": t.phase, "phase_trial": t.phase_trial,
            "sequence_id": t.sequence_id, "condition": t.condition, "choice": "A", "grade_a": 7,
            "grade_b": 5, "reviews": 0, "rt_choice_s": "1.2", "rt_grade_a_s": "2.0",
            "rt_grade_b_s": "1.5", "device_choice": "keys", "device_grade_a": "mouse",
            "device_grade_b": "keys", "clip_onset_s": "3.0", "clip_onset_utc": "x",
            "clip_duration_s": "0.35", "clip_start_latency_ms": "20.5", "frames_expected": 8,
            "frames_shown": 8, "flips": 24, "presented_frames": 8, "longest_gap_ms": "50.0",
            "max_flip_interval_ms": "16.7", "video_error": "", "trial_start_utc": "s",
            "trial_end_utc": "e", "simulated": 0, "speed": 1, "interruptions": 0,
            "user_agent": "test", "screen": "1280x720@1", "window": "1280x720",
            "refresh_estimate_hz": 60,
            "frames": [[0, i, i * 0.05, i * 0.05, i + 1, i * 0.05] for i in range(8)]}
    body.update(over)
    return body


def _rows(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_trials_are_written_in_the_lab_format_and_never_overwritten(server):
    assert _post(server, "session", _session(server, "P01")) == (200, {"ok": True, "run": 1, "confirmed": []})
    for n in (1, 2, 3):
        assert _post(server, "trial", _trial(server, "P01", n))[0] == 200
    # the same trial again (a page that did not get the confirmation): confirmed, not doubled
    assert _post(server, "trial", _trial(server, "P01", 2)) == (200, {"ok": True, "trial": 2, "duplicate": True})
    # the same trial with other answers: refused, the first answers stay
    st, out = _post(server, "trial", _trial(server, "P01", 2, grade_a=1))
    assert st == 409 and "already stored" in out["error"]
    folder = server.sink.folder("P01")
    with open(folder / "trials.csv", newline="") as fh:
        header = next(csv.reader(fh))
    assert tuple(header[:len(TRIAL_COLUMNS)]) == TRIAL_COLUMNS           # the lab's columns first
    assert header[len(TRIAL_COLUMNS):] == [c for c in defaults.ONLINE_COLUMNS if c not in TRIAL_COLUMNS]
    rows = _rows(folder / "trials.csv")
    trials, _ = make_trials(server.sink.sset, "P01", lab.EXPERIMENT_SEED, 2)
    assert [r["trial"] for r in rows] == ["1", "2", "3"]
    for r, t in zip(rows, trials):
        assert (r["sequence_id"], r["condition"], r["team_a"], r["team_b"], r["stimulus_file"],
                r["stimulus_sha256"], r["rank_a"]) == (t.sequence_id, t.condition, t.team_a,
                                                      t.team_b, t.file, t.sha256, str(t.rank_a))
        assert (r["source"], r["grade_a"], r["frames_flagged"], r["frames_late"]) == ("online", "7", "0", "0")
    frames = _rows(folder / "frames.csv")
    assert tuple(list(frames[0])[:len(FRAME_COLUMNS)]) == FRAME_COLUMNS
    assert len(frames) == 24 and {f["late"] for f in frames} == {"0"}
    info = json.loads((folder / "session.json").read_text())
    assert info["source"] == "online" and info["trials_done"] == 3
    assert [t["sequence_id"] for t in info["trial_order"]] == [t.sequence_id for t in trials]
    # a reload: a second run; the state lists the confirmed trials
    st, out = _post(server, "session", _session(server, "P01"))
    assert st == 200 and out["run"] == 2 and out["confirmed"] == [1, 2, 3]
    # a trial that shows too few frames is flagged by the lab's rule
    # frame 2 held for 3 periods (frames 3 and 4 skipped): late frame and frames_late = 1
    held = [[0, i, t, p, i + 1, t] for i, (t, p) in enumerate(
        [(0.0, 0.0), (0.05, 0.05), (0.1, 0.1), (0.25, 0.25), (0.3, 0.3), (0.35, 0.35)])]
    assert _post(server, "trial", _trial(server, "P01", 4, frames_shown=5, frames=held))[0] == 200
    last = _rows(folder / "trials.csv")[-1]
    assert (last["frames_flagged"], last["frames_late"], last["frames_dropped"]) == ("1", "1", "3")
    assert [f["late"] for f in _rows(folder / "frames.csv") if f["trial"] == "4"] == ["0", "0", "0", "1", "0", "0"]


def test_text_cells_of_online_rows_are_escaped(server):
    """A user agent (or any text the page sends) that begins with = + - @ is stored with the
    lab's escape (experiment.store.escape_cell); the statistics stay numbers."""
    assert _post(server, "session", _session(server, "P02"))[0] == 200
    body = _trial(server, "P02", 1, user_agent="=HYPERLINK(\"http://x\")", window="@1x1",
                  video_error="+err", grade_a=0)
    assert _post(server, "trial", body)[0] == 200
    row = _rows(server.sink.folder("P02") / "trials.csv")[0]
    assert (row["user_agent"], row["window"], row["video_error"]) == (
        "'=HYPERLINK(\"http://x\")", "'@1x1", "'+err")
    assert (row["grade_a"], row["screen"]) == ("0", "1280x720@1")


@pytest.mark.parametrize("pid", ["../x", "a b", "ä", "", "P" * 65, "x/y", None, 12])
def test_bad_participant_ids_are_refused(server, pid):
    st, out = _post(server, "session", dict(_session(server, "ok"), participant=pid))
    assert st == 400 and "letters, digits, _ and -" in out["error"]
    assert not server.sink.data_dir.exists() or [p.name for p in server.sink.data_dir.iterdir()] == [
        defaults.SERVE_LOCK_FILE]


def test_malformed_posts_get_a_4xx_with_the_reason(server):
    pid = "P_2-b"
    assert _post(server, "trial", _trial(server, pid, 1))[0] == 409          # no session yet
    assert _post(server, "session", _session(server, pid))[0] == 200
    st, out = _post(server, "trial", None, raw=b"{not json")
    assert st == 400 and "not valid JSON" in out["error"]
    body = _trial(server, pid, 1)
    del body["choice"]
    assert _post(server, "trial", body) == (400, {"ok": False, "error": "'choice' is missing"})
    st, out = _post(server, "trial", _trial(server, pid, 1, grade_b=13))
    assert st == 400 and "'grade_b' is 13" in out["error"]
    st, out = _post(server, "trial", _trial(server, pid, 1, condition="both" if
                                            server.sink.order(pid)[0][0].condition != "both" else "none"))
    assert st == 409 and "lab's order" in out["error"]
    st, out = _post(server, "trial", _trial(server, pid, 1, frames=[[0, 0, "x", 0, 0, 0]]))
    assert st == 400 and "'frames'[0]" in out["error"]
    st, out = _post(server, "trial", None, raw=b"x" * 10,
                    headers={"Content-Length": str(defaults.MAX_POST_BYTES + 1)})
    assert st == 413
    assert _post(server, "nonsense", {"participant": pid})[0] == 404
    order = _session(server, pid)
    order["trial_order"] = order["trial_order"][::-1]
    st, out = _post(server, "session", order)
    assert st == 409 and "differs from the lab's" in out["error"]
    assert _rows(server.sink.folder(pid) / "trials.csv") == []                 # nothing written


def test_a_lab_folder_is_never_touched(server):
    folder = server.sink.data_dir / "P07"
    folder.mkdir(parents=True)
    (folder / "session.json").write_text(json.dumps({"format": "vrc-session", "participant": "P07"}))
    before = (folder / "session.json").read_bytes()
    st, out = _post(server, "session", _session(server, "P07"))
    assert st == 409 and "not an online session" in out["error"]
    assert (folder / "session.json").read_bytes() == before and len(list(folder.iterdir())) == 1


def test_a_row_cut_by_a_crash_is_set_aside_on_restart(site, tmp_path):
    sink = DataSink(site, tmp_path / "data", log=lambda m: None)
    srv = type("S", (), {"sink": sink})
    secret = sink.handle("session", _session(srv, "P03"))["secret"]
    sink.handle("trial", _trial(srv, "P03", 1), secret)
    path = sink.folder("P03") / "trials.csv"
    with open(path, "ab") as fh:
        fh.write(b"P03,1,2,practice")                        # the server died mid-write
    sink2 = DataSink(site, tmp_path / "data", log=lambda m: None)
    srv.sink = sink2
    assert sink2.state("P03", secret)["confirmed"] == [1]
    assert sink2.handle("trial", _trial(srv, "P03", 2), secret) == {"ok": True, "trial": 2}
    assert [r["trial"] for r in _rows(path)] == ["1", "2"]
    assert (path.with_name("trials.csv.partial")).read_bytes() == b"P03,1,2,practice\n"


def test_site_build_refuses_and_names_what_is_missing(site, tmp_path, monkeypatch):
    other = tmp_path / "not-a-site"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    with pytest.raises(SessionError, match="not a site made by"):
        build_site(site / "stimuli", other, log=lambda m: None)
    with pytest.raises(SessionError, match="index.browser.min.js: missing.*npm ci"):
        build_site(site / "stimuli", tmp_path / "s2", node_modules=tmp_path, log=lambda m: None)
    assert (site.parent / "site.jzip").is_file()
    import zipfile
    names = zipfile.ZipFile(site.parent / "site.jzip").namelist()
    assert "site.jas" in names and "site/index.html" in names and "site/lib/jspsych.js" in names
    jas = json.loads(zipfile.ZipFile(site.parent / "site.jzip").read("site.jas"))
    assert jas["data"]["componentList"][0]["htmlFilePath"] == "index.html"
    assert b"jatos.js" in zipfile.ZipFile(site.parent / "site.jzip").read("site/index.html")
    for f in (site / "lib").iterdir():                      # nothing on the page refers to a CDN
        assert b"unpkg.com" not in f.read_bytes() and b"sourceMappingURL" not in f.read_bytes()
    assert json.loads((site / "site.json").read_text())["libraries"]["jspsych"].startswith("8.")


def test_texts_and_colour_names_are_the_labs():
    from experiment.screens import colour_name as lab_colour, load_texts as lab_texts
    for lang in lab.LANGS:
        ours, theirs = load_texts(lang), lab_texts(lang)
        for k, v in theirs.items():
            assert ours[{"end": "lab_end", "instructions": "lab_instructions"}.get(k, k)] == v, (lang, k)
        assert "Esc" not in ours["instructions"]           # no Esc online: closing the page is safe
        assert ours["instructions"].count("\n") == theirs["instructions"].count("\n")
        for hexc in ("#1f5fd0", "#d02a1f", "#e0e0e0", "#30a040", "#ff9900"):
            assert colour_name(hexc, ours) == lab_colour(hexc, theirs)


def test_jatos_result_data_import_writes_what_the_server_writes(server, site, tmp_path):
    from experiment.online.jatos import import_results
    posts = [("session", _session(server, "J1"))] + [("trial", _trial(server, "J1", n)) for n in (1, 2)]
    for kind, body in posts:                       # the same posts through the server ...
        assert _post(server, kind, body)[0] == 200
    lines = "\n".join(json.dumps({"kind": k, "body": b}) for k, b in posts)
    res = tmp_path / "jatos_results.txt"
    res.write_text(lines + "\n")
    import_results(res, site, tmp_path / "imported", log=lambda m: None)   # ... and from JATOS
    a, b = server.sink.folder("J1"), tmp_path / "imported" / "J1"
    strip = lambda rows: [{k: v for k, v in r.items() if k != "received_utc"} for r in rows]  # noqa: E731
    assert strip(_rows(a / "trials.csv")) == strip(_rows(b / "trials.csv"))
    assert _rows(a / "frames.csv") == _rows(b / "frames.csv")
    counts = import_results(res, site, tmp_path / "imported", log=lambda m: None)  # again: no change
    assert counts == {"lines": 3, "stored": 1, "again": 2, "other_browser": 0} and len(_rows(b / "trials.csv")) == 2
    res.write_text(lines + "\nnot json\n")
    with pytest.raises(SessionError, match=r"jatos_results.txt, line 4: not a post"):
        import_results(res, site, tmp_path / "imported", log=lambda m: None)


def test_a_study_file_sets_the_session_settings(site, tmp_path):
    import dataclasses

    from stimuli.stimset import paper_study, study_toml
    study = tmp_path / "study.toml"
    study.write_text(study_toml(dataclasses.replace(paper_study(), practice=3, break_every=2,
                                                    anchor_low="awful")))
    out = build_site(site / "stimuli", tmp_path / "s", study=study, log=lambda m: None)
    info = json.loads((out / "site.json").read_text())
    assert (info["practice"], info["break_every"]) == (3, 2)
    cfg = json.loads((out / "config.js").read_text().split("=", 1)[1].rstrip().rstrip(";"))
    assert cfg["texts"]["anchor_low"] == "awful" and cfg["study"]["session"]["practice"] == 3
    sink = DataSink(out, tmp_path / "d", log=lambda m: None)         # the server follows it
    assert sum(t.phase == "practice" for t in sink.order("P1")[0]) == 3
