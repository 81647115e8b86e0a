"""`vrc online bench --load N`: N simulated participants posting to `vrc online serve` at once.

Each participant is an HTTP client of its own (aiohttp, one connection, as a browser keeps one)
that posts what the page posts, in the page's order: ``api/session`` (keeping the secret it
gets), one ``api/trial`` per trial of the lab's order for its ID (with a frame log of one
viewing, as big as the page's), ``api/debrief``, ``api/finish``. A post that gets no answer
or a 5xx is sent again as the page does (after 1 s, doubling to 8 s). Trials come every
``pace`` seconds per participant (the page's ~25 s compressed, or 0: flat out), the starts
spread over the first interval. The run is bounded: new trials stop after ``duration``
seconds, every client stops at ``duration + grace``.

The server is `vrc online serve` as a child process on a free port of 127.0.0.1 (or one
already running: ``url``, ``data``, ``server_pid``); ``kill_at`` SIGKILLs it that many seconds
into the run and starts it again at once. Reported: post latency (p50, p99, max) of the trial
posts that were answered, posts per second, retries, the server's CPU time and peak RSS, and
every acknowledged trial against the rows on disk (lost, duplicated).
"""
from __future__ import annotations

import asyncio
import csv
import json
import random
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import orjson

from experiment.errors import SessionError

GRACE_S = 60.0
ROOT = Path(__file__).resolve().parents[2]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class ChildServer:
    """`vrc online serve` as a child process (so that it can be SIGKILLed for real)."""

    def __init__(self, site: Path, data: Path, port: int, workers: int = 1):
        self.cmd = [sys.executable, "-m", "vrc", "online", "serve", str(site), "--data", str(data),
                    "--port", str(port), "--workers", str(workers)]
        self.port, self.proc, self.log = port, None, tempfile.TemporaryFile()

    def start(self, timeout: float = 60.0) -> "ChildServer":
        self.proc = subprocess.Popen(self.cmd, cwd=ROOT, stdout=self.log, stderr=subprocess.STDOUT)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            try:
                socket.create_connection(("127.0.0.1", self.port), timeout=0.5).close()
                return self
            except OSError:
                if self.proc.poll() is not None:
                    self.log.seek(0)
                    raise SessionError(f"the server did not start: {self.log.read().decode()[-500:]}")
                time.sleep(0.05)
        raise SessionError(f"the server did not start within {timeout:g} s")

    def kill(self) -> None:
        self.proc.send_signal(signal.SIGKILL)
        self.proc.wait(10)

    def stop(self) -> None:
        if self.proc and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(40)
            except subprocess.TimeoutExpired:
                self.proc.kill()


class Meter:
    """CPU seconds and peak RSS of the server (its worker processes too), sampled every 0.2 s;
    a restarted server's CPU is added to the killed one's."""

    def __init__(self):
        self.rss_max = 0
        self._cpu: dict[int, tuple[float, float]] = {}    # pid -> (first, last) CPU seconds
        self._pid: int | None = None
        self._stop = threading.Event()
        self._th = threading.Thread(target=self._run, daemon=True)

    def watch(self, pid: int) -> None:
        self._pid = pid

    def start(self) -> None:
        self._th.start()

    @property
    def cpu(self) -> float:
        return sum(last - first for first, last in self._cpu.values())

    def _sample(self) -> None:
        import psutil
        try:
            p = psutil.Process(self._pid)
            procs = [p] + p.children(recursive=True)
            rss = 0
            for q in procs:
                t = q.cpu_times()
                cpu = t.user + t.system
                first = self._cpu.get(q.pid, (cpu, cpu))[0]
                self._cpu[q.pid] = (first, cpu)
                rss += q.memory_info().rss
        except psutil.Error:
            return
        self.rss_max = max(self.rss_max, rss)

    def _run(self) -> None:
        while not self._stop.is_set():
            if self._pid:
                self._sample()
            self._stop.wait(0.2)

    def stop(self) -> None:
        self._stop.set()
        self._th.join(2)


_FRAMES: dict[tuple[int, float], list] = {}


def _trial_body(pid: str, t, run: int, rng: random.Random, fps: float = 20.0) -> dict:
    n = t.frames
    frames = _FRAMES.get((n, fps))              # the page's frame log of one viewing
    if frames is None:
        frames = _FRAMES[(n, fps)] = [[0, i, round(i / fps, 6), round(i / fps, 6), i + 1,
                                       round(i / fps + 0.002, 6)] for i in range(n)]
    return {"participant": pid, "run": run, "trial": t.trial, "phase": t.phase,
            "phase_trial": t.phase_trial, "sequence_id": t.sequence_id, "condition": t.condition,
            "stimulus_file": t.file, "stimulus_sha256": t.sha256,
            "choice": rng.choice("AB"), "grade_a": rng.randint(0, 12), "grade_b": rng.randint(0, 12),
            "reviews": rng.randint(0, 1), "rt_choice_s": "1.2000", "rt_grade_a_s": "2.0000",
            "rt_grade_b_s": "1.5000", "device_choice": "keys", "device_grade_a": "mouse",
            "device_grade_b": "keys", "clip_onset_s": "3.0000", "clip_onset_utc": "",
            "clip_duration_s": f"{n / fps:.4f}", "clip_start_latency_ms": "20.5",
            "frames_expected": n, "frames_shown": n, "flips": 3 * n, "presented_frames": n,
            "longest_gap_ms": "50.0", "max_flip_interval_ms": "16.700", "video_error": "",
            "trial_start_utc": "", "trial_end_utc": "", "simulated": 1, "speed": 10,
            "interruptions": 0, "user_agent": "vrc-online-bench", "screen": "1920x1080@1",
            "window": "1920x1080", "refresh_estimate_hz": 60, "frames": frames}


class Client:
    """One simulated participant."""

    def __init__(self, bench: "LoadBench", k: int):
        self.b, self.pid = bench, f"LOAD{k:04d}"
        self.rng = random.Random(k)
        self.secret: str | None = None
        self.acked: list[int] = []
        self.complete = False

    async def post(self, http, kind: str, body: dict, measure: bool = False) -> dict | None:
        wait = 1.0
        while time.monotonic() < self.b.hard_end:
            headers = {"Content-Type": "application/json"}
            if self.secret:
                headers["X-VRC-Secret"] = self.secret
            data = orjson.dumps(body)
            t0 = time.perf_counter()
            try:
                async with http.post(f"{self.b.url}api/{kind}", data=data, headers=headers) as res:
                    status, text = res.status, await res.read()
                    timing = res.headers.get("Server-Timing", "")
            except Exception:             # refused, reset, timed out: the page tries again
                self.b.retries += 1
                await asyncio.sleep(wait)
                wait = min(wait * 2, 8.0)
                continue
            if measure:
                self.b.latencies.append(time.perf_counter() - t0)
                if "dur=" in timing:
                    self.b.server_ms.append(float(timing.split("dur=")[1].split(";")[0]))
            if status == 200:
                return orjson.loads(text)
            if status < 500:
                self.b.refused.append(f"{self.pid} {kind}: {status} {text[:120]!r}")
                return None
            self.b.retries += 1
            await asyncio.sleep(wait)
            wait = min(wait * 2, 8.0)
        return None

    async def run(self, http) -> None:
        b = self.b
        trials, seed = b.order(self.pid)
        await asyncio.sleep(self.rng.uniform(0, b.pace or 0.05))
        ans = await self.post(http, "session", {
            "participant": self.pid, "participant_source": "participant", "run": 1,
            "participant_seed": str(seed), "manifest_sha256": b.manifest, "speed": 10,
            "lang": "en", "start_utc": "", "user_agent": "vrc-online-bench", "screen": "1920x1080@1",
            "window": "1920x1080", "refresh_estimate_hz": 60, "simulated": True,
            "trial_order": [[t.trial, t.phase, t.sequence_id, t.condition] for t in trials]})
        if ans is None:
            return
        self.secret = ans.get("secret") or self.secret
        start = time.monotonic()
        for k, t in enumerate(trials):
            due = start + (k + 1) * b.pace
            if due > b.end:
                return
            await asyncio.sleep(max(0.0, due - time.monotonic()))
            if (await self.post(http, "trial", _trial_body(self.pid, t, 1, self.rng, b.fps), True)) is None:
                return
            self.acked.append(t.trial)
        debrief = {"participant": self.pid, "lang": "en", "time_utc": "", "simulated": True,
                   "answers": [{"id": "debrief_1", "question": "q", "answer": "bench", "rt_s": 1.0}]}
        if await self.post(http, "debrief", debrief) is None:
            return
        ans = await self.post(http, "finish", {"participant": self.pid, "run": 1, "status": "complete"})
        self.complete = bool(ans and ans.get("status") == "complete")


class LoadBench:
    def __init__(self, url: str, order, manifest: str, pace: float, duration: float):
        self.url, self.order, self.manifest, self.pace = url, order, manifest, pace
        self.duration = duration
        self.latencies: list[float] = []
        self.server_ms: list[float] = []       # the server's own time per post (Server-Timing)
        self.retries = 0
        self.refused: list[str] = []

    async def run(self, clients: list[Client], kill=None) -> float:
        import aiohttp
        t0 = time.monotonic()
        self.end, self.hard_end = t0 + self.duration, t0 + self.duration + GRACE_S
        timeout = aiohttp.ClientTimeout(total=10.0)
        https = [aiohttp.ClientSession(connector=aiohttp.TCPConnector(limit=1), timeout=timeout)
                 for _ in clients]
        tasks = [asyncio.create_task(c.run(h)) for c, h in zip(clients, https)]
        if kill is not None:
            tasks.append(asyncio.create_task(kill()))
        try:
            await asyncio.gather(*tasks)
        finally:
            for h in https:
                await h.close()
        return time.monotonic() - t0


def _run(coro):
    """On uvloop where it is there (the clients' own CPU time is part of every figure)."""
    try:
        import uvloop
        return uvloop.run(coro)
    except ImportError:
        return asyncio.run(coro)


def _rows_on_disk(data: Path, pid: str) -> list[int]:
    path = data / pid / "trials.csv"
    if not path.is_file():
        return []
    with open(path, newline="") as fh:
        return [int(r["trial"]) for r in csv.DictReader(fh)]


def _pct(xs: list[float], q: float) -> float:
    if not xs:
        return float("nan")
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(round(q * (len(xs) - 1))))]


def run_load(stimuli: Path, n: int, *, pace: float = 2.5, duration: float = 60.0,
             kill_at: float | None = None, workers: int = 1, url: str | None = None,
             data: Path | None = None, server_pid: int | None = None,
             workdir: Path | None = None, practice: int | None = None, log=print) -> dict:
    """Run the load benchmark; returns (and logs) the figures. ``workdir``: build the site and
    keep the data there (default: a temporary folder, removed)."""
    from experiment.design import make_trials
    from experiment.stimset import load_stimulus_set

    if n < 1 or n > 2000:
        raise SessionError(f"--load {n}: expected 1 to 2000 participants")
    sset = load_stimulus_set(stimuli)
    with tempfile.TemporaryDirectory(prefix="vrc-online-load-") as tmp:
        tmp = workdir or tmp
        srv = None
        if url is None:
            srv, url, info, data = _own_server(stimuli, Path(tmp), practice, workers)
            server_pid = srv.proc.pid
        else:
            import httpx
            url = url.rstrip("/") + "/"
            info = httpx.get(url + "site.json", timeout=10).json()
        seed, practice = int(info["experiment_seed"]), int(info["practice"])
        orders: dict[str, tuple] = {}

        def order(pid):
            if pid not in orders:
                orders[pid] = make_trials(sset, pid, seed, practice)
            return orders[pid]

        bench = LoadBench(url, order, sset.manifest_sha256, pace, duration)
        bench.fps = sset.clips[0].fps
        meter = Meter()
        if server_pid:
            meter.watch(server_pid)
        meter.start()
        clients = [Client(bench, k) for k in range(n)]
        kills: list[float] = []
        kill = _killer(srv, meter, kill_at, kills) if (kill_at is not None and srv) else None
        try:
            wall = _run(bench.run(clients, kill))
        finally:
            meter.stop()
            if srv:
                srv.stop()
        out = _figures(bench, clients, meter, wall, data, n=n, pace=pace, duration=duration,
                       workers=workers, kills=len(kills))
    log(f"load: {n} participants, a trial every {pace:g} s each, {duration:g} s"
        f"{f', server SIGKILLed at {kill_at:g} s and restarted' if kills else ''}: "
        f"{out['trial_posts_answered']} trial posts answered ({out['posts_per_s']}/s), latency "
        f"p50 {out['latency_ms_p50']} ms, p99 {out['latency_ms_p99']} ms, max "
        f"{out['latency_ms_max']} ms (in the server: p50 {out['server_ms_p50']} ms, p99 "
        f"{out['server_ms_p99']} ms); {out['retries']} retries; server CPU {out['server_cpu_s']} s "
        f"({out['server_cpu_percent']} % of one core), RSS max {out['server_rss_mb_max']} MB; "
        f"acknowledged {out['acknowledged']}, rows on disk {out['rows_on_disk']}, lost "
        f"{out['lost']}, duplicated {out['duplicated']}; sessions complete "
        f"{out['sessions_complete']} of {n}")
    return out


def _own_server(stimuli: Path, tmp: Path, practice: int | None, workers: int):
    """(server, its url, site.json, its data folder): the site built in ``tmp`` and served by
    a child process on a free port."""
    from experiment.online.site import build_site
    site = build_site(stimuli, tmp / "site", practice=practice, log=lambda m: None)
    info = json.loads((site / "site.json").read_text())
    data = tmp / "data"
    port = _free_port()
    srv = ChildServer(site, data, port, workers).start()
    return srv, f"http://127.0.0.1:{port}/", info, data


def _killer(srv: "ChildServer", meter: "Meter", kill_at: float, kills: list[float]):
    """The coroutine that SIGKILLs the server at ``kill_at`` s and starts it again (the
    meter follows the new process; ``kills`` gets the time)."""
    async def kill():
        await asyncio.sleep(kill_at)
        loop = asyncio.get_running_loop()
        srv.kill()
        kills.append(time.monotonic())
        await loop.run_in_executor(None, srv.start)
        meter.watch(srv.proc.pid)
    return kill


def _figures(bench: "LoadBench", clients: list, meter: "Meter", wall: float, data: Path | None,
             *, n: int, pace: float, duration: float, workers: int, kills: int) -> dict:
    """The benchmark's figures: posts and latencies, the server's CPU and memory, and the
    rows acknowledged against those on disk (lost, duplicated)."""
    lost = dup = 0
    on_disk = 0
    for c in clients:
        rows = _rows_on_disk(data, c.pid) if data else []
        on_disk += len(rows)
        lost += len(set(c.acked) - set(rows))
        dup += len(rows) - len(set(rows))
    lat = bench.latencies
    return {"participants": n, "pace_s": pace, "duration_s": duration, "workers": workers,
            "wall_s": round(wall, 2), "trial_posts_answered": len(lat),
            "posts_per_s": round(len(lat) / wall, 1) if wall else 0.0,
            "latency_ms_p50": round(1000 * _pct(lat, 0.50), 1),
            "latency_ms_p99": round(1000 * _pct(lat, 0.99), 1),
            "latency_ms_max": round(1000 * max(lat), 1) if lat else float("nan"),
            "server_ms_p50": round(_pct(bench.server_ms, 0.50), 1),
            "server_ms_p99": round(_pct(bench.server_ms, 0.99), 1),
            "retries": bench.retries, "refused": bench.refused[:5], "refused_n": len(bench.refused),
            "acknowledged": sum(len(c.acked) for c in clients), "rows_on_disk": on_disk,
            "lost": lost, "duplicated": dup,
            "sessions_complete": sum(c.complete for c in clients),
            "server_cpu_s": round(meter.cpu, 2),
            "server_cpu_percent": round(100 * meter.cpu / wall, 1) if wall else 0.0,
            "server_rss_mb_max": round(meter.rss_max / 2 ** 20, 1), "server_kills": kills}
