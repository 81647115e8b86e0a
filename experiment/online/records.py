"""The online session's data: posts from the page -> ``DATA/<participant>/`` in the lab's format.

:class:`DataSink` is what `vrc online serve` (and `vrc online import` for JATOS results) runs
every post through. It checks the site's stimulus set (every clip's sha256) once, derives each
participant's trial order with the lab's own :func:`experiment.design.make_trials` and refuses a
page whose order differs, takes each trial's identity (sequence, condition, teams, ranks, clip
file and sha256) from that order and only the answers and timings from the page, and writes

- ``trials.csv``: the lab's columns (:data:`experiment.store.TRIAL_COLUMNS`) then
  :data:`experiment.online.defaults.ONLINE_COLUMNS`; one row per trial, appended with one write
  and fsync before the page gets its confirmation;
- ``frames.csv``: the lab's frame columns plus the browser's, one row per presented frame;
- ``session.json`` (the lab's keys, ``source = "online"``, one ``runs`` entry per page load) and
  ``debrief.json``, written atomically.

Nothing is ever overwritten: a trial posted again with the same answers is confirmed again, one
with other answers is refused (409), a folder of a lab session is never touched.
"""
from __future__ import annotations

import csv
import getpass
import hashlib
import hmac
import io
import json
import math
import os
import re
import secrets
import socket
import threading
from contextlib import contextmanager
from datetime import datetime, timezone
from pathlib import Path

import orjson

from experiment import defaults as lab
from experiment.design import make_trials
from experiment.errors import SessionError
from experiment.online import defaults
from experiment.stimset import load_stimulus_set
from experiment.study import grade_range
from experiment.store import (FRAME_COLUMNS, LOCK_FILE, TEXT_COLUMNS, TRIAL_COLUMNS,
                              cut_partial_row, is_disk_full)
from formats.cells import csv_line as _csv_line
from formats.cells import csv_lines as _csv_lines
from formats.cells import escape_row
from formats.files import append_synced as append_durable
from formats.files import write_json
from formats.ids import case_twin, reserved_name_problem
from formats.locks import flock_wait
from formats.options import option_problem

COLUMNS: tuple[str, ...] = tuple(TRIAL_COLUMNS) + tuple(
    c for c in defaults.ONLINE_COLUMNS if c not in TRIAL_COLUMNS)
FRAMES_COLUMNS: tuple[str, ...] = tuple(FRAME_COLUMNS) + tuple(
    c for c in defaults.FRAME_EXTRA_COLUMNS if c not in FRAME_COLUMNS)
_ID = re.compile(defaults.PARTICIPANT_PATTERN)
#: The text columns of an online row (the lab's and the browser's): escaped as the lab's are.
ONLINE_TEXT_COLUMNS: frozenset[str] = TEXT_COLUMNS | {"source", "user_agent", "screen", "window",
                                                      "video_error", "received_utc"}
#: A presented frame is late when it came more than this many frame periods after the one
#: before (one extra refresh at 60 Hz makes a 20 fps frame 1.33 periods long).
LATE_FACTOR = 1.2


class PostError(Exception):
    """A post that is refused: HTTP ``status``, a one-line ``message`` for the page and, for
    a 403, a ``reason`` the page acts on (``open_elsewhere``)."""

    def __init__(self, status: int, message: str, reason: str | None = None):
        super().__init__(message)
        self.status = status
        self.message = message
        self.reason = reason


#: How long a post waits for another process's post on the same participant (s).
LOCK_WAIT_S = 10.0


def secret_hash(secret: str) -> str:
    """What session.json keeps of a session's secret: its sha256 (hex)."""
    return hashlib.sha256(secret.encode("utf-8")).hexdigest()


def _disk_error(exc: OSError, pid: str) -> PostError:
    """A failed write as a 5xx the page retries (it keeps the data)."""
    if is_disk_full(exc):
        return PostError(507, f"the server's disk is full; nothing of this post was stored "
                              f"for {pid} (the page keeps it and sends it again)")
    return PostError(500, f"the server could not write {pid}'s data ({exc.strerror}); nothing "
                          f"of this post was stored (the page keeps it and sends it again)")


@contextmanager
def participant_lock(folder: Path, wait_s: float = LOCK_WAIT_S):
    """An exclusive ``flock`` on the participant's folder for one post, across processes.

    Two servers (or workers, or an import and a server) on one data folder take turns: each
    post reads the folder's state again under the lock, so one trial can never be stored
    twice. (A lab session's folder is refused by its session.json before anything is written.)
    """
    fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY)    # the folder itself: no file made
    try:
        if not flock_wait(fd, wait_s):
            raise PostError(409, f"{folder}: in use by another process (a lab session or "
                                 f"another server); nothing was changed")
        yield
    finally:
        os.close(fd)                       # drops the flock


def write_json_atomic(path: Path, obj, *, rename_durable: bool = True) -> None:
    """JSON as :func:`experiment.store.write_json_atomic` writes it (:func:`formats.files.write_json`).

    ``rename_durable=False`` (a trial's session.json: only trials_done and frames_bytes change)
    skips the folder's fsync after the rename: the file is complete either way (fsync before
    the rename), and an older one left by a power cut is brought up to date from the rows by
    :meth:`DataSink._repair`. One fsync less per trial post.
    """
    write_json(path, obj, default=str, sync_folder=rename_durable)


def _utc() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="milliseconds")


def check_participant(pid) -> str:
    """A participant ID that can be a folder on every lab computer (PostError 400 if not)."""
    if not isinstance(pid, str) or not _ID.match(pid):
        raise PostError(400, f"participant {pid!r}: use letters, digits, _ and - only "
                             f"(1-64 characters)")
    problem = reserved_name_problem(pid)                 # the lab's rule (formats.ids)
    if problem:
        raise PostError(400, problem)
    return pid


# --- field checks (each names the field and what was expected) ------------------------------
def _get(body: dict, key: str):
    if key not in body:
        raise PostError(400, f"'{key}' is missing")
    return body[key]


def _int(body: dict, key: str, lo: int, hi: int) -> int:
    v = _get(body, key)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not float(v).is_integer() \
            or not lo <= v <= hi:
        raise PostError(400, f"'{key}' is {v!r}, expected a whole number from {lo} to {hi}")
    return int(v)


def _num(body: dict, key: str, lo: float, hi: float, *, empty: bool = False) -> float | None:
    v = _get(body, key)
    if empty and (v is None or v == ""):
        return None
    try:
        x = float(v) if not isinstance(v, bool) else float("nan")
    except (TypeError, ValueError):
        x = float("nan")
    if not (math.isfinite(x) and lo <= x <= hi):
        raise PostError(400, f"'{key}' is {v!r}, expected a number from {lo:g} to {hi:g}")
    return x


def _str(body: dict, key: str, choices: tuple[str, ...] | None = None, *, empty: bool = True) -> str:
    v = _get(body, key)
    if v is None and empty:
        return ""
    if not isinstance(v, str) or len(v) > defaults.MAX_TEXT or (not empty and not v):
        raise PostError(400, f"'{key}' is {str(v)[:40]!r}, expected text (at most "
                             f"{defaults.MAX_TEXT} characters)")
    problem = None if choices is None else option_problem(v, choices, f"'{key}' is", sep=",")
    if problem:
        raise PostError(400, problem)
    return v.replace("\r", " ").replace("\n", " ")


class DataSink:
    """Receives the posts of one site into ``data_dir``.

    Safe for threads and for several processes on one ``data_dir`` (server workers, two
    servers, an import): each post holds the participant's lock (a thread lock, then
    :func:`participant_lock`) and reads the folder's state from disk under it.

    ``client_secrets``: the page makes the session's secret itself (JATOS, where no server
    answers the page) and sends it in every post; `vrc online import` checks it the same way.
    Otherwise the first session post is answered with a new secret (:mod:`secrets`).
    """

    def __init__(self, site: Path | str, data_dir: Path | str, log=print,
                 client_secrets: bool = False):
        self.site = Path(site)
        self.data_dir = Path(data_dir)
        self.log = log
        info_path = self.site / "site.json"
        try:
            self.info = json.loads(info_path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise SessionError(f"{info_path}: missing; SITE must be a folder made by "
                               f"`vrc online build`") from None
        except json.JSONDecodeError as exc:
            raise SessionError(f"{info_path}: line {exc.lineno}: not valid JSON ({exc.msg})") from None
        if self.info.get("format") != defaults.SITE_FORMAT:
            raise SessionError(f"{info_path}: 'format' is {self.info.get('format')!r}, expected "
                               f"{defaults.SITE_FORMAT!r}")
        self.sset = load_stimulus_set(self.site / "stimuli")
        if self.sset.manifest_sha256 != self.info.get("manifest_sha256"):
            raise SessionError(f"{self.site / 'stimuli' / 'manifest.json'}: not the manifest the "
                               f"site was built from; build the site again")
        self.seed = int(self.info["experiment_seed"])
        self.practice = int(self.info["practice"])
        self.grade_min, self.grade_max = grade_range(self.info.get("study") or self.sset.study)
        self.client_secrets = client_secrets
        self.lock = threading.Lock()               # guards the dicts below
        self._locks: dict[str, threading.Lock] = {}
        self._orders: dict[str, list] = {}
        self._stored: dict[str, tuple[tuple, dict[int, tuple]]] = {}

    # --- participant folders ------------------------------------------------------------
    def order(self, pid: str):
        """The lab's trial list of a participant (experiment.design.make_trials)."""
        order = self._orders.get(pid)
        if order is None:
            order = self._orders[pid] = make_trials(self.sset, pid, self.seed, self.practice)
        return order

    def folder(self, pid: str) -> Path:
        return self.data_dir / pid

    def _read_session(self, pid: str) -> dict | None:
        path = self.folder(pid) / lab.SESSION_FILE
        if not self.folder(pid).exists() or self._leftover(pid):
            return None
        try:
            info = orjson.loads(path.read_bytes())
        except (OSError, orjson.JSONDecodeError):
            info = None
        if not isinstance(info, dict) or info.get("source") != "online":
            raise PostError(409, f"participant {pid} already has data that is not an online "
                                 f"session of this site ({self.folder(pid)}); nothing was changed. "
                                 f"Use another participant ID")
        if info.get("stimuli", {}).get("manifest_sha256") != self.sset.manifest_sha256:
            raise PostError(409, f"participant {pid} started with another stimulus set; nothing "
                                 f"was changed")
        return info

    def _leftover(self, pid: str) -> bool:
        """A folder from a start that died before session.json: only the two headers."""
        folder = self.folder(pid)
        names = {p.name for p in folder.iterdir()}
        if lab.SESSION_FILE in names or not names <= {lab.TRIALS_FILE, lab.FRAMES_FILE, LOCK_FILE}:
            return False
        t = folder / lab.TRIALS_FILE
        return not t.is_file() or t.read_bytes().count(b"\n") <= 1

    def _stored_trials(self, pid: str) -> dict[int, tuple]:
        """trial number -> (choice, grade_a, grade_b, reviews) of the rows in trials.csv."""
        path = self.folder(pid) / lab.TRIALS_FILE
        try:
            st = os.stat(path)
            sig = (st.st_size, st.st_mtime_ns, st.st_ino)
        except FileNotFoundError:
            sig = None
        cached = self._stored.get(pid)
        if cached is not None and cached[0] == sig:      # another process wrote nothing since
            return cached[1]
        if cut_partial_row(path):                         # a row cut short by a crash
            st = os.stat(path)
            sig = (st.st_size, st.st_mtime_ns, st.st_ino)
        data = path.read_bytes() if path.is_file() else b""
        rows = list(csv.DictReader(io.StringIO(data.decode("utf-8"))))
        stored = {int(r["trial"]): (r["choice"], r["grade_a"], r["grade_b"], r["reviews"])
                  for r in rows}
        self._stored[pid] = (sig, stored)
        return stored

    def _repair(self, pid: str, info: dict) -> None:
        """Make frames.csv and session.json agree with trials.csv, the commit record.

        A trial's frames are appended before its row; a post that failed (a full disk) or
        died between the two leaves frame rows past ``frames_bytes`` of the last committed
        trial: they are cut. A row committed before session.json was written (a kill just
        then) counts: trials_done follows the rows.
        """
        folder = self.folder(pid)
        stored = self._stored_trials(pid)
        fpath = folder / lab.FRAMES_FILE
        try:
            fsize = fpath.stat().st_size
        except FileNotFoundError:
            return
        fb = info.get("frames_bytes")
        if len(stored) == info.get("trials_done") and isinstance(fb, int) and fsize > fb:
            os.truncate(fpath, fb)
            self.log(f"{pid}: {fsize - fb} bytes of frame rows of an unconfirmed trial removed")
        elif len(stored) != info.get("trials_done"):
            info["trials_done"] = len(stored)
            info["frames_bytes"] = fsize
            write_json_atomic(folder / lab.SESSION_FILE, info)

    def _header(self, path: Path, default: tuple[str, ...]) -> tuple[str, ...]:
        with open(path, newline="", encoding="utf-8") as fh:
            first = fh.readline()
        return tuple(next(csv.reader([first]))) if first else default

    # --- the posts ----------------------------------------------------------------------
    @contextmanager
    def _participant(self, pid: str):
        """This participant's posts one at a time: in this process, then across processes."""
        with self.lock:
            tlock = self._locks.setdefault(pid, threading.Lock())
        with tlock:
            folder = self.folder(pid)
            if not folder.is_dir():
                yield                              # nothing to lock yet (see _session)
                return
            with participant_lock(folder):
                yield

    def handle(self, kind: str, body, secret: str | None = None) -> dict:
        """One post; returns the JSON answer or raises PostError.

        ``secret``: the session's secret (the page's ``X-VRC-Secret`` header); a ``secret``
        field of the body is used where the header is missing (JATOS result lines).
        """
        if not isinstance(body, dict):
            raise PostError(400, "expected a JSON object")
        pid = check_participant(body.get("participant"))
        if secret is None and isinstance(body.get("secret"), str):
            secret = body["secret"]
        if kind not in ("session", "trial", "debrief", "finish"):
            raise PostError(404, f"unknown data endpoint {kind!r} (session, trial, debrief, finish)")
        run = None
        if kind == "session":
            run = self._session_run(pid, body)     # checked before any folder is made
            self._make_folder(pid)
        with self._participant(pid):
            try:
                if kind == "session":
                    return self._session(pid, body, secret, run)
                info = self._read_session(pid)
                if info is None:
                    raise PostError(409, f"participant {pid}: no session started (the page "
                                         f"posts api/session first)")
                self._check_owner(pid, info, secret)
                self._repair(pid, info)
                return getattr(self, f"_{kind}")(pid, body, info)
            except OSError as exc:             # a full disk: the page keeps it and retries
                self._stored.pop(pid, None)
                raise _disk_error(exc, pid) from None

    def _check_owner(self, pid: str, info: dict, secret: str | None) -> None:
        """403 unless ``secret`` is the session's (only its sha256 is stored)."""
        want = (info.get("owner") or {}).get("secret_sha256")
        if want is None:
            if self.client_secrets:
                return           # a JATOS export from before secrets: JATOS's links protect it
            raise PostError(403, f"participant {pid}: the session has no owner (released by the "
                                 f"experimenter); reload the page to continue it",
                            reason="released")
        if not secret:
            raise PostError(403, f"participant {pid}: the session is open in another browser or "
                                 f"on another device (this page has not its secret); nothing was "
                                 f"changed", reason="open_elsewhere")
        if not hmac.compare_digest(secret_hash(secret), want):
            raise PostError(403, f"participant {pid}: the secret sent is not this session's (it "
                                 f"is open in another browser or on another device); nothing "
                                 f"was changed", reason="open_elsewhere")

    def state(self, pid: str, secret: str | None = None) -> dict:
        """The confirmed trials (only those whose row and frames are on disk)."""
        pid = check_participant(pid)
        with self._participant(pid):
            info = self._read_session(pid)
            if info is None:
                return {"participant": pid, "confirmed": [], "debrief": False, "status": None}
            if (info.get("owner") or {}).get("secret_sha256") is not None:
                self._check_owner(pid, info, secret)
            try:
                self._repair(pid, info)
            except OSError as exc:
                raise _disk_error(exc, pid) from None
            return {"participant": pid, "confirmed": sorted(self._stored_trials(pid)),
                    "debrief": (self.folder(pid) / lab.DEBRIEF_FILE).is_file(),
                    "status": info.get("status")}

    def _make_folder(self, pid: str) -> None:
        """DATA/<pid>/, refused where another participant's folder differs only in case (one
        folder on the case-insensitive file systems of macOS and Windows)."""
        other = case_twin(self.data_dir, pid)               # the lab's rule (formats.ids)
        if other is not None:
            raise PostError(409, f"participant {pid}: the data folder already has {other!r}, "
                                 f"which differs only in case (one folder on macOS and Windows); "
                                 f"use another participant ID")
        if (self.data_dir / pid).is_dir():
            return
        try:
            self.data_dir.mkdir(parents=True, exist_ok=True)
            os.mkdir(self.folder(pid))
        except FileExistsError:
            pass                                   # another process made it just now
        except OSError as exc:
            raise _disk_error(exc, pid) from None

    def _session_run(self, pid: str, body: dict) -> dict:
        """The page's session post checked against the lab's order; its ``runs`` entry."""
        trials, pseed = self.order(pid)
        want = [[t.trial, t.phase, t.sequence_id, t.condition] for t in trials]
        got = body.get("trial_order")
        if got != want:
            raise PostError(409, f"the page's trial order for {pid} differs from the lab's "
                                 f"(experiment.design); the site is out of date: build it again")
        if str(body.get("participant_seed")) != str(pseed):
            raise PostError(409, f"participant seed {body.get('participant_seed')!r} differs from "
                                 f"the lab's {pseed}")
        if body.get("manifest_sha256") != self.sset.manifest_sha256:
            raise PostError(409, "the page was built from another stimulus set than this server's")
        run = {"run": None, "page_run": _int(body, "run", 1, 10 ** 6), "start_utc": _utc(),
               "page_start_utc": _str(body, "start_utc"), "status": "in_progress",
               "end_utc": None, "simulated": bool(body.get("simulated")),
               "simulate_seed": body.get("simulate_seed"),
               "speed": _num(body, "speed", 0.01, 16), "lang": _str(body, "lang"),
               "first_trial": body.get("first_trial"), "user_agent": _str(body, "user_agent"),
               "screen": _str(body, "screen"), "window": _str(body, "window"),
               "refresh_estimate_hz": _num(body, "refresh_estimate_hz", 0, 10000, empty=True),
               "browser": body.get("browser") if isinstance(body.get("browser"), dict) else None,
               "participant_source": _str(body, "participant_source"),
               "prolific": body.get("prolific") if isinstance(body.get("prolific"), dict) else None}
        return run

    def _session(self, pid: str, body: dict, secret: str | None, run: dict) -> dict:
        trials, pseed = self.order(pid)
        info = self._read_session(pid)
        folder = self.folder(pid)
        answer = {}
        if info is not None:
            owner = info.get("owner") or {}
            if owner.get("secret_sha256") is not None:
                self._check_owner(pid, info, secret)
            else:                                  # released (or from before secrets): claimed anew
                answer["secret"] = self._claim(info, secret)
            self._repair(pid, info)
        if info is None:
            for name in (lab.TRIALS_FILE, lab.FRAMES_FILE):  # a start that died before session.json
                (folder / name).unlink(missing_ok=True)
            append_durable(folder / lab.TRIALS_FILE, _csv_line(COLUMNS))
            append_durable(folder / lab.FRAMES_FILE, _csv_line(FRAMES_COLUMNS))
            self._stored.pop(pid, None)
            sset = self.sset
            info = {
                "format": defaults.SESSION_FORMAT, "format_version": 1, "source": "online",
                "participant": pid, "session": lab.SESSION_LABEL, "task": lab.TASK,
                "status": "in_progress", "created_utc": _utc(), "end_utc": None,
                "experiment_seed": self.seed, "participant_seed": int(pseed),
                "seed_rule": "sha256('<experiment_seed>:<participant>')[:8] big-endian -> numpy "
                             "default_rng: practice = choice(pool, n, replace=False), main = "
                             "permutation(pool); pool = clips sorted by (sequence_id, condition) "
                             "(derived in the browser by a port of experiment.design, checked here "
                             "against experiment.design.make_trials)",
                "settings": {"practice": self.practice, "break_every": self.info.get("break_every"),
                             "lang": self.info.get("lang"), "ready_s": lab.READY_S,
                             "grade_min": self.grade_min, "grade_max": self.grade_max,
                             "max_reviews": lab.MAX_REVIEWS},
                "stimuli": {"folder": str(sset.folder), "manifest_sha256": sset.manifest_sha256,
                            "created": sset.manifest.get("created"),
                            "settings": sset.manifest.get("settings", {}),
                            "teams": sset.manifest.get("teams", []), "clips": len(sset.clips)},
                "study": self.info.get("study"),
                "online": {"site": str(self.site.resolve()), "site_id": self.info.get("site_id"),
                           "libraries": self.info.get("libraries")},
                "n_trials": len(trials), "n_practice": sum(t.phase == "practice" for t in trials),
                "n_main": sum(t.phase == "main" for t in trials),
                "trial_order": [t.to_dict() for t in trials], "runs": [], "trials_done": 0,
                "frames_bytes": (folder / lab.FRAMES_FILE).stat().st_size,
            }
            answer["secret"] = self._claim(info, secret)
            self.log(f"{pid}: new online session ({len(trials)} trials)")
        else:
            self.log(f"{pid}: page loaded again (run {len(info['runs']) + 1}); "
                     f"{len(self._stored_trials(pid))} trials stored")
        for r in info["runs"]:
            if r.get("status") == "in_progress":
                r["status"] = "left"              # that page was closed or reloaded
        run["run"] = len(info["runs"]) + 1
        info["runs"].append(run)
        if info["status"] != "complete":
            info["status"] = "in_progress"
        write_json_atomic(folder / lab.SESSION_FILE, info)
        if not self.client_secrets and answer.get("secret"):
            return {"ok": True, "run": run["run"], "confirmed": sorted(self._stored_trials(pid)),
                    "secret": answer["secret"]}
        return {"ok": True, "run": run["run"], "confirmed": sorted(self._stored_trials(pid))}

    def _claim(self, info: dict, secret: str | None) -> str | None:
        """A new owner: a new secret (>= 128 bits), of which only the sha256 is kept; under
        ``client_secrets`` the page's own (none from before secrets: no owner)."""
        if self.client_secrets:
            if not secret:
                info["owner"] = {"secret_sha256": None, "claimed_utc": _utc(), "by": "jatos"}
                return None
            new = secret
        else:
            new = secrets.token_urlsafe(32)       # 256 bits
        info["owner"] = {"secret_sha256": secret_hash(new), "claimed_utc": _utc(),
                         "by": "page" if self.client_secrets else "server"}
        return new

    def _trial(self, pid: str, body: dict, info: dict) -> dict:
        trials, _ = self.order(pid)
        n = _int(body, "trial", 1, len(trials))
        t = trials[n - 1]
        for key in ("phase", "phase_trial", "sequence_id", "condition"):
            if body.get(key) != getattr(t, key):
                raise PostError(409, f"trial {n}: '{key}' is {body.get(key)!r}, the lab's order "
                                     f"has {getattr(t, key)!r}")
        answers = (_str(body, "choice", ("A", "B")),
                   str(_int(body, "grade_a", self.grade_min, self.grade_max)),
                   str(_int(body, "grade_b", self.grade_min, self.grade_max)),
                   str(_int(body, "reviews", 0, 10000)))
        stored = self._stored_trials(pid)
        if n in stored:
            if stored[n] == answers:
                return {"ok": True, "trial": n, "duplicate": True}
            raise PostError(409, f"trial {n} of {pid} is already stored with other answers; "
                                 f"nothing was changed")
        clip = self.sset.clip(t.sequence_id, t.condition)
        shown = _int(body, "frames_shown", 0, 10 ** 6)
        run = _int(body, "run", 1, 10 ** 6)
        latency = _num(body, "clip_start_latency_ms", -1e6, 1e7, empty=True)
        gap = _num(body, "longest_gap_ms", 0, 1e7, empty=True)
        hz = _num(body, "refresh_estimate_hz", 0, 10000, empty=True)
        speed = _num(body, "speed", 0.01, 16)
        frames = self._frame_rows(pid, n, run, clip.fps * speed, clip.fps, body.get("frames"),
                                  _num(body, "refresh_estimate_hz", 0, 10000, empty=True))
        flip_gap = _num(body, "max_flip_interval_ms", 0, 1e7, empty=True)
        row = {c: "" for c in COLUMNS}
        row.update({
            "participant": pid, "session": lab.SESSION_LABEL, "trial": n, "phase": t.phase,
            "phase_trial": t.phase_trial, "sequence_id": t.sequence_id, "condition": t.condition,
            "team_a": t.team_a, "team_b": t.team_b, "rank_a": t.rank_a, "rank_b": t.rank_b,
            "choice": answers[0], "grade_a": answers[1], "grade_b": answers[2],
            "reviews": answers[3],
            "rt_choice_s": f"{_num(body, 'rt_choice_s', 0, 1e6):.4f}",
            "rt_grade_a_s": f"{_num(body, 'rt_grade_a_s', 0, 1e6):.4f}",
            "rt_grade_b_s": f"{_num(body, 'rt_grade_b_s', 0, 1e6):.4f}",
            "device_choice": _str(body, "device_choice", ("keys", "mouse")),
            "device_grade_a": _str(body, "device_grade_a", ("keys", "mouse")),
            "device_grade_b": _str(body, "device_grade_b", ("keys", "mouse")),
            "clip_onset_s": _fmt(_num(body, "clip_onset_s", -1e9, 1e9, empty=True)),
            "clip_onset_utc": _str(body, "clip_onset_utc"),
            "clip_duration_s": _fmt(_num(body, "clip_duration_s", 0, 1e6, empty=True)),
            "frames_expected": clip.frames, "frames_shown": shown,
            "frames_dropped": max(clip.frames - shown, 0),
            "flips": _int(body, "flips", 0, 10 ** 7),
            "stimulus_file": clip.file, "stimulus_sha256": clip.sha256,
            "trial_start_utc": _str(body, "trial_start_utc"),
            "trial_end_utc": _str(body, "trial_end_utc"), "run": run,
            "simulated": _int(body, "simulated", 0, 1), "speed": speed,
            "interruptions": _int(body, "interruptions", 0, 10000),
            # the lab's presentation columns, measured the browser's way (docs/online.md)
            "frames_late": sum(r["late"] for r in frames if r["viewing"] == 0),
            "max_flip_interval_ms": "" if flip_gap is None else f"{flip_gap:.3f}",
            "refresh_hz": "" if hz is None else f"{hz:g}",
            "source": "online", "user_agent": _str(body, "user_agent"),
            "screen": _str(body, "screen"), "window": _str(body, "window"),
            "refresh_estimate_hz": "" if hz is None else f"{hz:g}",
            "clip_start_latency_ms": "" if latency is None else f"{latency:.1f}",
            "presented_frames": _int(body, "presented_frames", 0, 10 ** 7),
            "longest_gap_ms": "" if gap is None else f"{gap:.1f}",
            "frames_flagged": int(shown < lab.MIN_FRAME_SHARE * clip.frames),
            "video_error": _str(body, "video_error"), "received_utc": _utc(),
        })
        self._commit(pid, info, row, frames)
        stored[n] = answers
        self.log(f"{pid}: trial {n}/{len(trials)} stored (frames shown {shown}/{clip.frames}, "
                 f"reviews {answers[3]})")
        return {"ok": True, "trial": n}

    def _commit(self, pid: str, info: dict, row: dict, frames: list[dict]) -> None:
        """The trial's frames, then its row (the commit), then session.json; all or nothing.

        A failed write (a full disk) cuts both files back to their old length and leaves
        session.json as it was, so the page's retry writes both (:meth:`_repair` does the
        same after a kill between the steps).
        """
        folder = self.folder(pid)
        tpath, fpath = folder / lab.TRIALS_FILE, folder / lab.FRAMES_FILE
        header = self._header(tpath, COLUMNS)      # an older file keeps its own columns
        fheader = self._header(fpath, FRAMES_COLUMNS)
        sizes = [(tpath, tpath.stat().st_size), (fpath, fpath.stat().st_size)]
        try:
            if frames:
                append_durable(fpath, _csv_lines([r.get(c, "") for c in fheader] for r in frames))
            cells = escape_row(row, ONLINE_TEXT_COLUMNS)   # formula injection (OWASP)
            append_durable(tpath, _csv_line(cells.get(c, "") for c in header))
            new = dict(info, trials_done=info.get("trials_done", 0) + 1,
                       frames_bytes=fpath.stat().st_size)
            write_json_atomic(folder / lab.SESSION_FILE, new, rename_durable=False)
        except OSError:
            for path, size in sizes:
                try:
                    os.truncate(path, size)
                except OSError:
                    pass
            raise
        info.update(new)

    @staticmethod
    def _frame_rows(pid: str, n: int, run: int, rate: float, fps: float, frames,
                    refresh_hz: float | None = None) -> list[dict]:
        """frames.csv rows; ``rate`` = clip frames per second of wall time (fps x speed).

        ``scheduled_frame`` is the frame the display time calls for, counted from the viewing's
        first frame. A frame is ``late`` when it reached the screen more than
        :data:`LATE_FACTOR` frame periods after the one before: the one before was held longer
        than its period (or frames were skipped), as a late flip of the lab's player holds the
        previous frame. The period is the clip's (1 / rate), or one screen refresh where that
        is longer (a clip sped up beyond the refresh rate skips frames by design). The browser's own clock may drift from the schedule by a frame without
        any frame being held, so the schedule is not the test.
        """
        if frames is None:
            return []
        if not isinstance(frames, list) or len(frames) > 10 ** 6:
            raise PostError(400, "'frames' is not a list of frame records")
        rows, prev, first, last_t = [], {}, {}, {}
        period = max(1.0 / rate, 1.0 / refresh_hz if refresh_hz else 0.0)
        for i, f in enumerate(frames):
            ok = (isinstance(f, list) and len(f) == 6 and all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in f))
            if not ok:
                raise PostError(400, f"'frames'[{i}] is {str(f)[:60]!r}, expected [viewing, "
                                     f"index, time s, media time s, presented frames, callback s]")
            viewing, flip, t, pts, presented, cb = f
            frame = int(round(pts * fps))
            start = first.setdefault(viewing, frame)
            scheduled = start + int(round(t * rate))
            late = viewing in last_t and (t - last_t[viewing]) > LATE_FACTOR * period
            last_t[viewing] = t
            rows.append({"participant": pid, "trial": n, "run": run, "viewing": int(viewing),
                         "flip": int(flip), "flip_time_s": f"{t:.6f}", "pts_s": f"{pts:.6f}",
                         "video_frame": frame, "new_frame": int(prev.get(viewing) != pts),
                         "scheduled_frame": scheduled, "late": int(late),
                         "presented_frames": int(presented), "callback_time_s": f"{cb:.6f}"})
            prev[viewing] = pts
        return rows

    def _debrief(self, pid: str, body: dict, info: dict) -> dict:
        answers = _get(body, "answers")
        if not isinstance(answers, list) or len(answers) > 20:
            raise PostError(400, "'answers' is not a list of answers")
        clean = []
        for i, a in enumerate(answers):
            if not isinstance(a, dict):
                raise PostError(400, f"'answers'[{i}] is not an object")
            clean.append({"id": _str(a, "id"), "question": _str(a, "question"),
                          "answer": _str(a, "answer"), "rt_s": _num(a, "rt_s", 0, 1e7)})
        record = {"participant": pid, "session": lab.SESSION_LABEL, "lang": _str(body, "lang"),
                  "time_utc": _str(body, "time_utc"), "simulated": bool(body.get("simulated")),
                  "source": "online", "answers": clean}
        path = self.folder(pid) / lab.DEBRIEF_FILE
        if path.is_file():
            old = json.loads(path.read_text(encoding="utf-8"))
            if old.get("answers") == clean:
                return {"ok": True, "duplicate": True}
            raise PostError(409, f"the debrief of {pid} is already stored with other answers")
        write_json_atomic(path, record)
        self.log(f"{pid}: debrief stored")
        return {"ok": True}

    def _finish(self, pid: str, body: dict, info: dict) -> dict:
        done = len(self._stored_trials(pid))
        complete = done == info["n_trials"] and (self.folder(pid) / lab.DEBRIEF_FILE).is_file()
        info["status"] = "complete" if complete else "in_progress"
        info["end_utc"] = _utc()
        info["trials_done"] = done
        if info["runs"]:
            info["runs"][-1].update(status="complete" if complete else "ended",
                                    end_utc=info["end_utc"])
        write_json_atomic(self.folder(pid) / lab.SESSION_FILE, info)
        self.log(f"{pid}: session {info['status']} ({done} of {info['n_trials']} trials)")
        return {"ok": True, "status": info["status"]}


def _fmt(x: float | None) -> str:
    return "" if x is None else f"{x:.4f}"


def release(data_dir: Path | str, pid: str, log=print) -> dict:
    """`vrc online release`: the session of ``pid`` loses its owner (its secret), so that the
    next page to open it (another browser or device) takes it over; recorded in session.json
    (``releases``). Returns the release record; SessionError if there is no online session."""
    check = check_participant
    try:
        check(pid)
    except PostError as exc:
        raise SessionError(exc.message) from None
    folder = Path(data_dir) / pid
    path = folder / lab.SESSION_FILE
    if not path.is_file():
        raise SessionError(f"{path}: no online session of participant {pid} in {data_dir}")
    try:
        with participant_lock(folder):
            try:
                info = json.loads(path.read_text(encoding="utf-8"))
            except json.JSONDecodeError as exc:
                raise SessionError(f"{path}: line {exc.lineno}: not valid JSON ({exc.msg})") from None
            if not isinstance(info, dict) or info.get("source") != "online":
                raise SessionError(f"{path}: not an online session; nothing was changed")
            owner = info.get("owner") or {}
            record = {"utc": _utc(), "by": f"{getpass.getuser()}@{socket.gethostname()}",
                      "previous_owner_claimed_utc": owner.get("claimed_utc"),
                      "previous_secret_sha256": owner.get("secret_sha256"),
                      "trials_done": info.get("trials_done")}
            info["owner"] = {"secret_sha256": None, "claimed_utc": None, "by": None}
            info.setdefault("releases", []).append(record)
            for r in info.get("runs", []):
                if r.get("status") == "in_progress":
                    r["status"] = "released"
            write_json_atomic(path, info)
    except PostError as exc:
        raise SessionError(exc.message) from None
    log(f"{pid}: released ({info.get('trials_done')} trials stored); the next page opened with "
        f"this ID continues the session")
    return record
