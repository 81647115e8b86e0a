"""The production server (Starlette on uvicorn) and the data layer's protections.

A real site (a synthetic set in the lab's format) behind the real server on a free port of
127.0.0.1: sessions only their owner can write (the secret), security headers on every
response, HTTP Range, a slow client beside others, the origin check, one server per data
folder and one writer per participant across processes, a trial whole or not at all on a full
disk (a small tmpfs), participant IDs every lab computer can store, SIGTERM during posts.
"""
from __future__ import annotations

import json
import os
import signal
import socket
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

import httpx
import pytest

from experiment.errors import SessionError
from experiment.online import defaults
from experiment.online.records import DataSink, release
from experiment.online.server import make_server
from experiment.online.site import build_site
from stimset_fixture import make_synthetic_set

ROOT = Path(__file__).resolve().parents[1]
VRC = [sys.executable, "-m", "vrc"]


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    base = tmp_path_factory.mktemp("online-server")
    sset = make_synthetic_set(base / "set", frames=8, resolution=(32, 18), n_sequences=2)
    return build_site(sset, base / "site", practice=2, log=lambda m: None)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _session(sink, pid):
    trials, seed = sink.order(pid)
    return {"participant": pid, "run": 1, "participant_seed": str(seed),
            "manifest_sha256": sink.sset.manifest_sha256, "speed": 1, "lang": "en",
            "start_utc": "", "user_agent": "test", "screen": "", "window": "",
            "refresh_estimate_hz": 60, "participant_source": "participant",
            "trial_order": [[t.trial, t.phase, t.sequence_id, t.condition] for t in trials]}


def _trial(sink, pid, n, **over):
    from experiment.online.load import _trial_body
    import random
    body = _trial_body(pid, sink.order(pid)[0][n - 1], 1, random.Random(n), 20.0)
    body.update(over)
    return body


def _post(srv, kind, body, secret=None, headers=None):
    h = {"Content-Type": "application/json", **(headers or {})}
    if secret:
        h[defaults.SECRET_HEADER] = secret
    r = httpx.post(f"{srv.url}api/{kind}", content=json.dumps(body), headers=h, timeout=20)
    return r.status_code, r.json()


def _snapshot(folder: Path) -> dict:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())} if folder.is_dir() else {}


def test_a_post_without_the_secret_or_with_another_ids_is_refused_and_nothing_written(server):
    sink = server.sink
    st, a = _post(server, "session", _session(sink, "OWNER"))
    assert st == 200 and len(a["secret"]) >= 22                    # >= 128 bits, urlsafe
    _, b = _post(server, "session", _session(sink, "OTHER"))
    info = json.loads((sink.folder("OWNER") / "session.json").read_text())
    assert a["secret"] not in json.dumps(info)                       # only its hash is kept
    assert info["owner"]["secret_sha256"] == __import__("hashlib").sha256(a["secret"].encode()).hexdigest()
    assert _post(server, "trial", _trial(sink, "OWNER", 1), a["secret"])[0] == 200
    before = _snapshot(sink.folder("OWNER"))
    for secret in (None, b["secret"], "x" * 43):                     # none, another ID's, a guess
        for kind, body in (("trial", _trial(sink, "OWNER", 2)), ("session", _session(sink, "OWNER")),
                           ("debrief", {"participant": "OWNER", "answers": []}),
                           ("finish", {"participant": "OWNER"})):
            st, out = _post(server, kind, body, secret)
            assert st == 403 and out["reason"] == "open_elsewhere" and "nothing was changed" in out["error"]
        r = httpx.get(f"{server.url}api/state", params={"participant": "OWNER"},
                      headers={defaults.SECRET_HEADER: secret} if secret else {})
        assert r.status_code == 403
    assert _snapshot(sink.folder("OWNER")) == before                 # not one byte written
    # the owner goes on; after a release the next page takes the session over (recorded)
    assert _post(server, "trial", _trial(sink, "OWNER", 2), a["secret"])[0] == 200
    rec = release(sink.data_dir, "OWNER", log=lambda m: None)
    assert rec["trials_done"] == 2
    st, c = _post(server, "session", _session(sink, "OWNER"))
    assert st == 200 and c["confirmed"] == [1, 2] and c["secret"] != a["secret"]
    assert _post(server, "trial", _trial(sink, "OWNER", 3), a["secret"])[0] == 403   # the old page
    assert _post(server, "trial", _trial(sink, "OWNER", 3), c["secret"])[0] == 200
    info = json.loads((sink.folder("OWNER") / "session.json").read_text())
    assert info["releases"][0]["previous_secret_sha256"] != info["owner"]["secret_sha256"]


def test_release_command_names_what_is_wrong(server, tmp_path):
    out = subprocess.run(VRC + ["online", "release", "--data", str(tmp_path / "none"), "P1"],
                         cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and "no online session of participant P1" in out.stderr
    _post(server, "session", _session(server.sink, "REL"))
    out = subprocess.run(VRC + ["online", "release", "--data", str(server.sink.data_dir), "REL"],
                         cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and "REL: released" in out.stdout


def test_security_headers_on_every_response(server):
    _, a = _post(server, "session", _session(server.sink, "H1"))
    responses = [
        httpx.get(server.url), httpx.get(server.url + "index.html"),
        httpx.get(server.url + "app/app.js"), httpx.get(server.url + "nothing-here"),
        httpx.get(server.url + "stimuli/"), httpx.get(server.url + "api/state?participant=H1"),
        httpx.get(server.url + "api/nothing"), httpx.post(server.url + "api/trial", content=b"{"),
        httpx.post(server.url + "api/trial", content=b"{}", headers={"Content-Type": "application/json"}),
        httpx.post(server.url + "api/session", content=b"{}", headers={"Content-Type": "text/plain"}),
        httpx.get(server.url + "api/state", params={"participant": "H1"},
                  headers={defaults.SECRET_HEADER: a["secret"]}),
    ]
    assert {r.status_code for r in responses} >= {200, 403, 404, 400, 415}
    for r in responses:
        assert r.headers["content-security-policy"].startswith("default-src 'self'")
        assert "script-src 'self';" in r.headers["content-security-policy"]
        assert r.headers["x-content-type-options"] == "nosniff"
        assert r.headers["referrer-policy"] == "no-referrer"
        assert "server" not in r.headers
    assert httpx.get(server.url + "app/app.js").headers["content-type"].startswith("text/javascript")
    assert httpx.get(server.url + "stimuli/").status_code == 404      # no directory listings


def test_clips_are_served_with_http_range(server, site):
    clip = next((site / "stimuli" / "videos").glob("*.mp4"))
    url = f"{server.url}stimuli/videos/{clip.name}"
    whole = httpx.get(url)
    assert whole.status_code == 200 and whole.headers["content-type"] == "video/mp4"
    assert whole.headers["accept-ranges"] == "bytes" and whole.content == clip.read_bytes()
    part = httpx.get(url, headers={"Range": "bytes=100-199"})
    assert part.status_code == 206 and part.content == clip.read_bytes()[100:200]
    assert part.headers["content-range"] == f"bytes 100-199/{clip.stat().st_size}"
    assert httpx.get(url, headers={"Range": f"bytes={clip.stat().st_size + 10}-"}).status_code == 416


def test_the_api_refuses_other_origins(server):
    body = _session(server.sink, "ORIG")
    st, out = _post(server, "session", body, headers={"Origin": "https://evil.example"})
    assert st == 403 and out["reason"] == "origin" and "another origin" in out["error"]
    st, out = _post(server, "session", body, headers={"Sec-Fetch-Site": "cross-site"})
    assert st == 403 and "another site" in out["error"]
    assert not server.sink.folder("ORIG").exists()
    host = server.url.rstrip("/").split("//")[1]
    assert _post(server, "session", body, headers={"Origin": f"http://{host}",
                                                   "Sec-Fetch-Site": "same-origin"})[0] == 200


def test_a_slow_client_does_not_delay_other_posts(server):
    sink = server.sink
    _, a = _post(server, "session", _session(sink, "FAST"))
    client = httpx.Client(timeout=20)

    def posts(first: int, k: int) -> list[float]:
        out = []
        for n in range(first, first + k):
            body = json.dumps(_trial(sink, "FAST", n))
            t0 = time.perf_counter()
            r = client.post(f"{server.url}api/trial", content=body, headers={
                "Content-Type": "application/json", defaults.SECRET_HEADER: a["secret"]})
            out.append(time.perf_counter() - t0)
            assert r.status_code == 200
        return out
    alone = posts(1, 5)
    slow = []
    stop = threading.Event()

    def slowloris(i):        # a post whose body comes at one byte per second
        s = socket.create_connection(server.server_address, timeout=30)
        slow.append(s)
        s.sendall(f"POST /api/trial HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
                  f"Content-Length: 100000\r\n\r\n".encode())
        while not stop.is_set():
            try:
                s.sendall(b" ")
            except OSError:
                return
            stop.wait(1.0)
    threads = [threading.Thread(target=slowloris, args=(i,), daemon=True) for i in range(5)]
    for t in threads:
        t.start()
    time.sleep(1.5)
    beside = posts(6, 5)
    stop.set()
    for s in slow:
        s.close()
    delay = statistics.median(beside) - statistics.median(alone)
    assert delay < 0.100, (alone, beside)


def test_a_connection_that_sends_no_request_is_closed(server, monkeypatch):
    s = socket.create_connection(server.server_address, timeout=defaults.HEADER_TIMEOUT_S + 10)
    s.sendall(b"GET / HT")                               # and then nothing
    t0 = time.monotonic()
    assert s.recv(100) == b""                            # closed by the server
    assert defaults.HEADER_TIMEOUT_S - 1 < time.monotonic() - t0 < defaults.HEADER_TIMEOUT_S + 5
    s.close()


def test_a_keep_alive_connection_that_drips_its_next_headers_is_closed(server):
    s = socket.create_connection(server.server_address, timeout=60)
    s.sendall(b"GET /index.html HTTP/1.1\r\nHost: x\r\n\r\n")
    assert s.recv(100).startswith(b"HTTP/1.1 200")
    t0 = time.monotonic()
    s.settimeout(1.0)
    closed = False
    for ch in b"GET / HTTP/1.1\r\nHost: x\r\nX-Slow: " + b"a" * 100:   # a byte a second
        try:
            s.sendall(bytes([ch]))
            while True:
                data = s.recv(65536)          # the rest of the first answer, then the close
                if not data:
                    closed = True
                    break
        except socket.timeout:
            pass
        except OSError:
            closed = True
        if closed:
            break
    s.close()
    limit = defaults.KEEP_ALIVE_S + defaults.HEADER_TIMEOUT_S
    assert closed and limit - 2 < time.monotonic() - t0 < limit + 5


@pytest.mark.parametrize("pid", ["CON", "con", "Nul", "COM1", "lpt9", "AUX", "PRN"])
def test_windows_reserved_names_are_refused(server, pid):
    st, out = _post(server, "session", _session(server.sink, "ok") | {"participant": pid})
    assert st == 400 and "Windows reserves" in out["error"]
    assert not server.sink.folder(pid).exists()


def test_ids_that_differ_only_in_case_are_refused(server):
    assert _post(server, "session", _session(server.sink, "Anna"))[0] == 200
    st, out = _post(server, "session", _session(server.sink, "ANNA"))
    assert st == 409 and "differs only in case" in out["error"] and "'Anna'" in out["error"]
    assert sorted(p.name for p in server.sink.data_dir.iterdir() if p.is_dir()) == ["Anna"]
    assert _post(server, "session", _session(server.sink, "COM10"))[0] == 200    # not reserved


def test_site_json_records_no_absolute_paths(site):
    text = (site / "site.json").read_text()
    info = json.loads(text)
    for v in info.values():
        assert not (isinstance(v, str) and os.path.isabs(v)), v
    assert str(site.parent) not in text and info["stimuli"] == "stimuli"


def test_two_servers_on_one_data_folder(site, tmp_path):
    data = tmp_path / "data"
    port = _free_port()
    first = subprocess.Popen(VRC + ["online", "serve", str(site), "--data", str(data), "--port",
                                    str(port)], cwd=ROOT, stdout=subprocess.PIPE,
                             stderr=subprocess.STDOUT, text=True)
    try:
        deadline = time.time() + 60
        while not (data / defaults.SERVE_LOCK_FILE).is_file() or not _listening(port):
            assert time.time() < deadline and first.poll() is None
            time.sleep(0.1)
        second = subprocess.run(VRC + ["online", "serve", str(site), "--data", str(data), "--port",
                                       str(_free_port())], cwd=ROOT, capture_output=True,
                                text=True, timeout=60)
        assert second.returncode == 2
        assert f"served by another `vrc online serve` (host {socket.gethostname()}, PID {first.pid}" \
            in second.stderr and len(second.stderr.strip().splitlines()) == 1
    finally:
        first.terminate()
        first.wait(30)


def _listening(port: int) -> bool:
    try:
        socket.create_connection(("127.0.0.1", port), timeout=0.5).close()
        return True
    except OSError:
        return False


def _race(site, data, pid, secret, n, grade, go, out):
    sink = DataSink(site, data, log=lambda m: None)
    go.wait()
    try:
        out.put(sink.handle("trial", _trial(sink, pid, n, grade_a=grade), secret))
    except Exception as exc:                               # noqa: BLE001 - reported to the test
        out.put(getattr(exc, "status", repr(exc)))


def test_two_processes_never_store_two_answers_for_one_trial(site, tmp_path):
    """Without the serve lock (workers, an import beside a server): the participant's flock."""
    import multiprocessing as mp
    data = tmp_path / "data"
    sink = DataSink(site, data, log=lambda m: None)
    secret = sink.handle("session", _session(sink, "RACE"))["secret"]
    ctx = mp.get_context("spawn")
    for n in (1, 2, 3):
        go, out = ctx.Event(), ctx.Queue()
        procs = [ctx.Process(target=_race, args=(site, data, "RACE", secret, n, g, go, out))
                 for g in (2, 9)]
        for p in procs:
            p.start()
        time.sleep(3)                                      # both have read the set
        go.set()
        got = sorted([out.get(timeout=60), out.get(timeout=60)], key=str)
        for p in procs:
            p.join(30)
        assert got[0] == 409 and got[1] == {"ok": True, "trial": n}, got
    rows = (data / "RACE" / "trials.csv").read_text().splitlines()[1:]
    assert [r.split(",")[2] for r in rows] == ["1", "2", "3"]


def test_workers_share_the_data_folder(site, tmp_path):
    data, port = tmp_path / "data", _free_port()
    proc = subprocess.Popen(VRC + ["online", "serve", str(site), "--data", str(data), "--port",
                                   str(port), "--workers", "2"], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        deadline = time.time() + 90
        while not _listening(port):
            assert time.time() < deadline and proc.poll() is None
            time.sleep(0.2)
        sink = DataSink(site, tmp_path / "unused", log=lambda m: None)
        url = f"http://127.0.0.1:{port}/"
        srv = type("S", (), {"url": url})
        secrets = {}
        for pid in ("W1", "W2", "W3"):
            st, a = _post(srv, "session", _session(sink, pid))
            assert st == 200
            secrets[pid] = a["secret"]
        for n in (1, 2, 3, 4):
            for pid in secrets:                # new connections: spread over both workers
                assert _post(srv, "trial", _trial(sink, pid, n), secrets[pid])[0] == 200
                assert _post(srv, "trial", _trial(sink, pid, n), secrets[pid])[1].get("duplicate")
        for pid in secrets:
            rows = (data / pid / "trials.csv").read_text().splitlines()[1:]
            assert [r.split(",")[2] for r in rows] == ["1", "2", "3", "4"]
            assert json.loads((data / pid / "session.json").read_text())["trials_done"] == 4
    finally:
        proc.send_signal(signal.SIGTERM)
        out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 0, out


def test_sigterm_finishes_the_posts_in_flight(site, tmp_path):
    data, port = tmp_path / "data", _free_port()
    proc = subprocess.Popen(VRC + ["online", "serve", str(site), "--data", str(data), "--port",
                                   str(port)], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    deadline = time.time() + 60
    while not _listening(port):
        assert time.time() < deadline and proc.poll() is None
        time.sleep(0.1)
    sink = DataSink(site, tmp_path / "unused", log=lambda m: None)
    srv = type("S", (), {"url": f"http://127.0.0.1:{port}/"})
    _, a = _post(srv, "session", _session(sink, "TERM"))
    # a post whose body is still arriving when SIGTERM comes: it is read, written, answered
    s = socket.create_connection(("127.0.0.1", port))
    body = json.dumps(_trial(sink, "TERM", 1)).encode()
    s.sendall(f"POST /api/trial HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nContent-Type: application/json"
              f"\r\n{defaults.SECRET_HEADER}: {a['secret']}\r\nContent-Length: {len(body)}\r\n\r\n".encode()
              + body[:100])
    time.sleep(2.0)                 # the server has read the headers: a request in flight
    proc.send_signal(signal.SIGTERM)
    time.sleep(0.5)
    s.sendall(body[100:])
    s.settimeout(30)
    answer = b""
    while b'"trial":1' not in answer:
        chunk = s.recv(65536)
        if not chunk:
            break
        answer += chunk
    answer = answer.decode()
    s.close()
    out, _ = proc.communicate(timeout=60)
    assert answer.startswith("HTTP/1.1 200") and '"trial":1' in answer
    assert proc.returncode == 0 and "server stopped" in out
    assert (data / "TERM" / "trials.csv").read_text().count("\n") == 2


# --- a full disk: a small tmpfs (root; the conftest fixture) --------------------------------
def test_a_full_disk_never_stores_a_trial_without_its_frames(site, tmp_path, tmpfs):
    disk = tmp_path / "disk"
    tmpfs(disk, "2m")
    try:
        srv = make_server(site, disk / "data", port=0, log=lambda m: None)
        th = threading.Thread(target=srv.serve_forever, daemon=True)
        th.start()
        try:
            sink = srv.sink
            _, a = _post(srv, "session", _session(sink, "FULL"))
            big = [[0, i, i * 0.05, i * 0.05, i + 1, i * 0.05] for i in range(2000)]   # ~100 KB
            statuses, n = [], 1
            fill = disk / "fill"
            while n <= len(sink.order("FULL")[0]) and len(statuses) < 40:
                st, out = _post(srv, "trial", _trial(sink, "FULL", n, frames=big, frames_shown=8), a["secret"])
                statuses.append(st)
                if st == 507:
                    assert "disk is full" in out["error"] and "nothing of this post was stored" in out["error"]
                    state = httpx.get(f"{srv.url}api/state", params={"participant": "FULL"},
                                      headers={defaults.SECRET_HEADER: a["secret"]}).json()
                    _check_whole(disk / "data" / "FULL", state["confirmed"])
                    if fill.exists():             # space again: the retry writes both
                        fill.unlink()
                    else:
                        break
                    continue
                assert st == 200 and "duplicate" not in out
                n += 1
                if n == 3:                        # fill the disk to the brim after two trials
                    try:
                        with open(fill, "wb") as fh:
                            while True:
                                fh.write(b"\0" * 4096)
                    except OSError:
                        pass
            assert 507 in statuses and statuses.count(200) >= 3, statuses
            state = httpx.get(f"{srv.url}api/state", params={"participant": "FULL"},
                              headers={defaults.SECRET_HEADER: a["secret"]}).json()
            _check_whole(disk / "data" / "FULL", state["confirmed"])
        finally:
            srv.shutdown()
            srv.server_close()
    finally:
        subprocess.run(["umount", "-l", str(disk)], capture_output=True)


def _check_whole(folder: Path, confirmed: list[int]) -> None:
    """Every confirmed trial has its row once and all its frame rows; nothing else is there."""
    import csv
    rows = list(csv.DictReader(open(folder / "trials.csv", newline="")))
    frames = list(csv.DictReader(open(folder / "frames.csv", newline="")))
    assert [int(r["trial"]) for r in rows] == confirmed
    assert sorted({int(f["trial"]) for f in frames}) == confirmed
    for n in confirmed:
        assert sum(int(f["trial"]) == n for f in frames) == 2000
    info = json.loads((folder / "session.json").read_text())
    assert info["trials_done"] == len(confirmed)
    assert info["frames_bytes"] == (folder / "frames.csv").stat().st_size


def test_a_kill_between_frames_and_row_is_repaired(site, tmp_path):
    sink = DataSink(site, tmp_path / "data", log=lambda m: None)
    secret = sink.handle("session", _session(sink, "KILL"))["secret"]
    sink.handle("trial", _trial(sink, "KILL", 1), secret)
    folder = sink.folder("KILL")
    with open(folder / "frames.csv", "ab") as fh:         # frames of trial 2, then the kill
        fh.write(b"KILL,2,1,0,0,0.000000,0.000000,0,1,0,0,1,0.000000\n")
    again = DataSink(site, tmp_path / "data", log=lambda m: None)
    assert again.state("KILL", secret)["confirmed"] == [1]
    assert again.handle("trial", _trial(again, "KILL", 2), secret) == {"ok": True, "trial": 2}
    frames = (folder / "frames.csv").read_text().splitlines()
    assert sum(line.startswith("KILL,2,") for line in frames) == 8      # once, from the retry
    # a kill after the row, before session.json: the row counts, its frames stay
    info = json.loads((folder / "session.json").read_text())
    sink3 = DataSink(site, tmp_path / "data", log=lambda m: None)
    sink3.handle("trial", _trial(sink3, "KILL", 3), secret)
    (folder / "session.json").write_text(json.dumps(info))            # as before trial 3
    sink4 = DataSink(site, tmp_path / "data", log=lambda m: None)
    assert sink4.state("KILL", secret)["confirmed"] == [1, 2, 3]
    assert json.loads((folder / "session.json").read_text())["trials_done"] == 3
    assert sum(line.startswith("KILL,3,") for line in (folder / "frames.csv").read_text().splitlines()) == 8


def test_jatos_lines_carry_the_pages_secret(site, tmp_path):
    from experiment.online.jatos import import_results
    sink = DataSink(site, tmp_path / "x", log=lambda m: None)
    mine, other = "a" * 64, "b" * 64
    lines = [("session", _session(sink, "J2") | {"secret": mine}),
             ("trial", _trial(sink, "J2", 1) | {"secret": mine}),
             ("session", _session(sink, "J2") | {"secret": other}),     # a second browser
             ("trial", _trial(sink, "J2", 2, grade_a=0) | {"secret": other}),
             ("trial", _trial(sink, "J2", 2) | {"secret": mine})]
    res = tmp_path / "results.txt"
    res.write_text("\n".join(json.dumps({"kind": k, "body": b}) for k, b in lines) + "\n")
    counts = import_results(res, site, tmp_path / "data", log=lambda m: None)
    assert counts == {"lines": 3, "stored": 3, "again": 0, "other_browser": 2}
    rows = (tmp_path / "data" / "J2" / "trials.csv").read_text().splitlines()[1:]
    assert len(rows) == 2 and mine not in (tmp_path / "data" / "J2" / "session.json").read_text()


def test_a_bad_site_is_refused_before_listening(tmp_path):
    with pytest.raises(SessionError, match="no index.html"):
        make_server(tmp_path, tmp_path / "data", port=0)
