"""A participant's data folder: written so that a crash or a power cut never costs an answer.

- ``trials.csv``: one row per finished trial, appended with a single ``write`` and ``fsync``-ed the
  moment the trial ends (the header is fsync-ed when the folder is made). A row cut short by a
  crash (no final newline) is moved to ``trials.csv.partial`` on resume and the trial shown again.
- ``frames.csv``: every flip of every clip presentation, appended and fsync-ed as each viewing
  ends (so every trial with a row has its complete frame log).
- ``session.json``, ``debrief.json``, the BIDS sidecar: written atomically (temporary file, fsync,
  rename, fsync of the folder), so a reader sees the old or the new version, never half of one.
- A participant folder is created with ``mkdir`` (fails if it exists): existing data is never
  overwritten; continuing needs ``--resume``.
- ``session.lock``: an exclusive ``flock`` held by the running process for the whole run (the
  kernel drops it when the process dies, so a crash never leaves a stale lock); a second run on
  the same folder is refused with the host, PID and start time of the one that holds it.
- ``session.reserve``: disk space reserved during a run and freed first on a full disk, so that
  the run's status can still be written. A failed append is cut back to the last complete row.
"""
from __future__ import annotations

import csv
import errno
import io
import json
import os
from pathlib import Path

from experiment import defaults
from experiment.errors import SessionError
from formats.cells import csv_line, unescape_cell
from formats.cells import escape_row as _escape_row
from formats.files import append_synced, fsync_dir, write_atomic, write_json
from formats.locks import FolderLock
from formats.frames import FRAME_COLUMNS
from formats.trials import TEXT_COLUMNS, TRIAL_COLUMNS

#: Columns of trials.csv and frames.csv, and which hold text: defined in formats (docs/trials.md).
#: Columns read as they are (statistics, numbers): never unescaped.
_STAT_COLUMNS: frozenset[str] = frozenset(TRIAL_COLUMNS) - TEXT_COLUMNS


def escape_row(row: dict, text_columns=TEXT_COLUMNS) -> dict:
    """``row`` with its text cells escaped (:func:`formats.cells.escape_cell`)."""
    return _escape_row(row, text_columns)


#: errno values that mean "no space left" (a full disk or an exhausted quota).
DISK_FULL = (errno.ENOSPC, errno.EDQUOT)
LOCK_FILE = "session.lock"
RESERVE_FILE = "session.reserve"
#: Space kept free during a run, released on a full disk to write the status (bytes).
RESERVE_BYTES = 1 << 20


def is_disk_full(exc: BaseException) -> bool:
    return isinstance(exc, OSError) and exc.errno in DISK_FULL


def write_json_atomic(path: Path, obj) -> None:
    """session.json, debrief.json, the BIDS sidecar: indented UTF-8 JSON (anything else as
    ``str``), written with :func:`formats.files.write_atomic`."""
    write_json(path, obj, default=str)


def cut_partial_row(path: Path) -> int:
    """Cut a trailing unfinished row (a crash mid-write) off the CSV file at ``path``.

    The cut bytes are appended to ``<file>.partial``, so nothing is lost. Returns the number of
    bytes cut (0 when the file ends with a complete row or does not exist).
    """
    path = Path(path)
    if not path.is_file():
        return 0
    data = path.read_bytes()
    if not data or data.endswith(b"\n"):
        return 0
    cut = data.rfind(b"\n") + 1
    append_synced(path.with_name(path.name + ".partial"), data[cut:] + b"\n")
    with open(path, "r+b") as fh:
        fh.truncate(cut)
        fh.flush()
        os.fsync(fh.fileno())
    return len(data) - cut


def free_bytes(folder: Path | str) -> tuple[Path, int]:
    """Free bytes (for an unprivileged user) on the file system of ``folder`` or of its nearest
    existing parent; returns that folder and the bytes."""
    p = Path(folder).absolute()
    while not p.exists() and p != p.parent:
        p = p.parent
    st = os.statvfs(p)
    return p, st.f_bavail * st.f_frsize


def session_bytes(n_trials: int, frames_per_clip: int, fps: float) -> int:
    """Disk space a session of ``n_trials`` trials needs, with margin.

    Per trial: the row in trials.csv, the BIDS copy and PsychoPy's csv and pickle (about 1 KB
    each), and the frame log of two viewings at up to 144 flips per second (about 70 bytes a
    flip); plus PsychoPy's log, session.json and the reserve; all doubled.
    """
    flips = 2 * (frames_per_clip / max(fps, 1.0)) * 144
    per_trial = 4096 + 70 * flips
    return int(2 * (n_trials * per_trial + (4 << 20))) + RESERVE_BYTES


def check_free_space(folder: Path | str, need: int, what: str) -> None:
    """Refuse (SessionError) when the file system of ``folder`` has less than ``need`` bytes."""
    where, free = free_bytes(folder)
    if free < need:
        raise SessionError(f"{where}: only {free / 1e6:.1f} MB free, {what} needs about "
                           f"{need / 1e6:.1f} MB (trial rows, frame logs, PsychoPy's copies, "
                           f"with margin); free some space or choose another --data folder")


class SessionStore:
    """The files of one participant folder ``DATA_DIR/<participant>/``."""

    def __init__(self, folder: Path | str):
        self.folder = Path(folder)
        self.trials_path = self.folder / defaults.TRIALS_FILE
        self.frames_path = self.folder / defaults.FRAMES_FILE
        self.session_path = self.folder / defaults.SESSION_FILE
        self.debrief_path = self.folder / defaults.DEBRIEF_FILE
        self.reserve_path = self.folder / RESERVE_FILE
        self._lock = FolderLock(self.folder / LOCK_FILE, self._refusal, error=SessionError)
        self._columns: dict[Path, tuple[str, ...]] = {}   # each file's header, read once

    def _refusal(self, holder: str) -> str:
        return (f"{self.folder}: in use by another run of `vrc session run` ({holder}); nothing "
                f"was changed. Wait until it ends (or end it), then --resume")

    # --- creating / opening ----------------------------------------------------------------
    def create(self) -> None:
        """Make the folder, lock it and write the file headers; refuse if the folder exists.

        If anything fails after the ``mkdir`` (a full disk), the new folder is removed again, so
        a failed start never leaves a folder that blocks the participant ID.
        """
        try:
            self.folder.parent.mkdir(parents=True, exist_ok=True)
            os.mkdir(self.folder)
        except FileExistsError:
            raise SessionError(
                f"{self.folder}: this participant already has data; nothing was changed. Use "
                f"--resume to continue that session, or choose another participant ID") from None
        except OSError as exc:
            raise SessionError(f"{self.folder}: cannot create the participant folder "
                               f"({exc.strerror})") from None
        try:
            self._lock.acquire(wait_s=2.0)    # a --resume that raced in gives up at once
            append_synced(self.trials_path, csv_line(TRIAL_COLUMNS))
            append_synced(self.frames_path, csv_line(FRAME_COLUMNS))
            fsync_dir(self.folder)
            fsync_dir(self.folder.parent)
        except OSError as exc:
            self.discard_new()
            raise SessionError(f"{self.folder}: cannot write the participant's files "
                               f"({exc.strerror}); nothing was kept") from None

    def lock(self) -> None:
        """Take the folder's exclusive lock for this run (SessionError if another run has it)."""
        self._lock.acquire()

    def unlock(self) -> None:
        self._lock.release()

    def locked(self) -> bool:
        """Does this process hold the folder's lock?"""
        return self._lock.fd is not None

    def discard_new(self) -> bool:
        """Remove a folder made by :meth:`create` in this run that holds no trial yet.

        Only the files a new run writes before its first trial are removed, and only while
        trials.csv holds no more than its header; anything else keeps the folder. Returns
        whether the folder is gone.
        """
        try:
            if self.trials_path.is_file() and self.trials_path.read_bytes().count(b"\n") > 1:
                return False
            for name in (defaults.TRIALS_FILE, defaults.FRAMES_FILE, defaults.SESSION_FILE,
                         defaults.SESSION_FILE + ".tmp", RESERVE_FILE, LOCK_FILE,
                         "psychopy.log"):
                try:
                    (self.folder / name).unlink()
                except FileNotFoundError:
                    pass
            self.unlock()
            os.rmdir(self.folder)
            return True
        except OSError:
            return False

    def reserve(self, nbytes: int = RESERVE_BYTES) -> bool:
        """Set ``nbytes`` of disk space aside (a file of zeros); False if there is no room."""
        try:
            append_synced(self.reserve_path, bytes(nbytes))
            return True
        except OSError:
            self.free_reserve()
            return False

    def free_reserve(self) -> None:
        try:
            self.reserve_path.unlink()
        except FileNotFoundError:
            pass

    def exists(self) -> bool:
        return self.folder.exists()

    def repair(self) -> str | None:
        """Cut a trailing partial row (from a crash mid-write) off trials.csv and frames.csv.

        The cut bytes are kept in ``<file>.partial``. Returns a note for session.json, or None.
        """
        notes = []
        for path in (self.trials_path, self.frames_path):
            n = cut_partial_row(path)
            if n:
                notes.append(f"{path.name}: cut {n} bytes of an unfinished row "
                             f"(kept in {path.name}.partial)")
        return "; ".join(notes) or None

    # --- trials ----------------------------------------------------------------------------
    def columns(self, path: Path, current: tuple[str, ...]) -> tuple[str, ...]:
        """The columns the file at ``path`` was started with.

        Versions only ever append columns, so a session started by an older version has a
        header that is a prefix of ``current``: a resumed run goes on writing exactly that
        file's columns (the file stays one consistent table; the newer columns stay empty).
        """
        if path in self._columns:
            return self._columns[path]
        try:
            with open(path, "rb") as fh:
                first = fh.readline()
        except OSError:
            return current                  # not made yet: nothing to remember
        header = tuple(first.decode("utf-8", "replace").rstrip("\r\n").split(","))
        cols = header if first.endswith(b"\n") and 0 < len(header) <= len(current) \
            and header == current[:len(header)] else current
        self._columns[path] = cols
        return cols

    def append_trial(self, row: dict) -> None:
        missing = [c for c in TRIAL_COLUMNS if c not in row]
        if missing:
            raise ValueError(f"trial row lacks {missing}")
        cols = self.columns(self.trials_path, TRIAL_COLUMNS)
        row = escape_row(row)
        append_synced(self.trials_path, csv_line(row[c] for c in cols))

    def append_frames(self, rows: list[dict]) -> None:
        if rows:
            cols = self.columns(self.frames_path, FRAME_COLUMNS)
            append_synced(self.frames_path,
                           b"".join(csv_line(r[c] for c in cols) for r in rows))

    def read_trials(self) -> list[dict]:
        """Rows of trials.csv as dicts of strings (complete rows only)."""
        if not self.trials_path.is_file():
            return []
        with open(self.trials_path, newline="", encoding="utf-8") as fh:
            text = fh.read()
        if text and not text.endswith("\n"):
            text = text[: text.rfind("\n") + 1]
        rows = []
        try:
            for row in csv.DictReader(io.StringIO(text)):
                rows.append(row)
        except csv.Error as exc:      # e.g. a field over csv's limit (a damaged file)
            raise SessionError(f"{self.trials_path}: line {len(rows) + 2}: not a trials.csv "
                               f"row ({exc})") from None
        header = tuple(text.split("\n", 1)[0].rstrip("\r").split(",")) if text else ()
        if header and header != TRIAL_COLUMNS[:len(header)]:
            raise SessionError(f"{self.trials_path}: line 1: unexpected header (not written by "
                               f"`vrc session run`: expected the columns {', '.join(TRIAL_COLUMNS)})")
        # Text cells were escaped against formula injection (older files: read as they are).
        rows = [{k: unescape_cell(v) if isinstance(v, str) and k not in _STAT_COLUMNS else v
                 for k, v in r.items()} for r in rows]
        # An older version's file (fewer columns): the newer columns read as empty.
        return [{**{c: "" for c in TRIAL_COLUMNS}, **r} for r in rows] \
            if header and len(header) < len(TRIAL_COLUMNS) else rows

    def check_rows(self, order: list[dict]) -> None:
        """Refuse (SessionError, one line) a trials.csv that a resume cannot trust.

        ``order``: session.json's ``trial_order``. Every row must be a trial of that order with
        its sequence, condition and phase, each trial once, in the order's sequence (rows are
        appended trial by trial, so anything else was edited or copied in by hand).
        """
        planned = {int(t["trial"]): t for t in order}
        rows = self.read_trials()
        fix = (f"keep a copy of {self.trials_path.name}, remove the rows that do not belong "
               f"(each trial once, in trial order; remove a trial's frames.csv rows with it "
               f"to show it again), then --resume again")
        seen: dict[int, int] = {}          # trial -> its line
        last = 0
        for line, row in enumerate(rows, start=2):
            where = f"{self.trials_path}, line {line}"
            try:
                t = int(row["trial"])
            except (TypeError, ValueError):
                raise SessionError(f"{where}: 'trial' is {row.get('trial')!r}, expected a "
                                   f"number; {fix}") from None
            if t in seen:
                raise SessionError(f"{where}: trial {t} is there twice (also line {seen[t]}); "
                                   f"{fix}")
            if t not in planned:
                raise SessionError(f"{where}: trial {t} is not in this session's order (trials "
                                   f"1-{len(planned)}); {fix}")
            p = planned[t]
            for k in ("sequence_id", "condition", "phase"):
                if str(row.get(k, "")) != str(p.get(k, "")):
                    raise SessionError(f"{where}: trial {t} has {k} {row.get(k)!r}, the "
                                       f"session's order {p.get(k)!r}; {fix}")
            if t < last:
                raise SessionError(f"{where}: trial {t} comes after trial {last} (rows out of "
                                   f"order); {fix}")
            seen[t], last = line, t       # so never more rows than trials
        # the rows are the order's first trials: a gap means a row was removed
        gap = next((t for t in sorted(planned) if t < last and t not in seen), None)
        if gap is not None:
            later = min(t for t in seen if t > gap)
            raise SessionError(f"{self.trials_path}, line {seen[later]}: trial {later} is there "
                               f"but trial {gap} has no row (a row removed?); {fix}")

    def completed_trials(self) -> set[int]:
        done = set()
        for line, row in enumerate(self.read_trials(), start=2):
            try:
                done.add(int(row["trial"]))
            except (TypeError, ValueError):
                raise SessionError(f"{self.trials_path}: line {line}: 'trial' is "
                                   f"{row.get('trial')!r}, expected a number") from None
        return done

    # --- json files ------------------------------------------------------------------------
    def read_session(self) -> dict:
        if not self.session_path.is_file():
            raise SessionError(f"{self.session_path}: missing, so this folder cannot be resumed "
                               f"(it was not made by `vrc session run`)")
        try:
            return json.loads(self.session_path.read_text(encoding="utf-8"))
        except json.JSONDecodeError as exc:
            raise SessionError(f"{self.session_path}: line {exc.lineno}: not valid JSON "
                               f"({exc.msg})") from None

    def write_session(self, info: dict) -> None:
        write_json_atomic(self.session_path, info)

    def write_debrief(self, info: dict) -> None:
        write_json_atomic(self.debrief_path, info)

    # --- BIDS ------------------------------------------------------------------------------
    def write_bids(self, participant: str, session: str, task: str = defaults.TASK,
                   kind: str = "rating") -> Path:
        """``sub-<ID>_task-<task>_beh.tsv`` (n/a for empty cells) and its JSON sidecar."""
        rows = self.read_trials()
        stem = f"sub-{participant}_task-{task}_beh"
        tsv = self.folder / f"{stem}.tsv"
        lines = ["\t".join(TRIAL_COLUMNS)] + [
            "\t".join((str(r[c]).replace("\t", " ") if r[c] != "" else "n/a") for c in TRIAL_COLUMNS)
            for r in map(escape_row, rows)]
        write_atomic(tsv, "\n".join(lines) + "\n")
        write_json_atomic(self.folder / f"{stem}.json", bids_sidecar(session, task, kind))
        return tsv


#: Column descriptions for the BIDS sidecar (and the source of docs/trials.md).
COLUMN_DESCRIPTIONS: dict[str, dict] = {
    "participant": {"Description": "Participant ID (letters and digits)."},
    "session": {"Description": "Session label."},
    "trial": {"Description": "Running number of the trial in the session, practice first (1..N); "
                             "unique per participant."},
    "phase": {"Description": "practice or main; only main trials enter the analysis.",
              "Levels": {"practice": "practice trial drawn at random from the pool",
                         "main": "one of the main trials (every clip once)"}},
    "phase_trial": {"Description": "Number of the trial within its phase (1..)."},
    "sequence_id": {"Description": "Attack sequence of the stimulus set (e.g. s01)."},
    "condition": {"Description": "Animation level of the clip.",
                  "Levels": {"none": "no running or kicking animation", "run": "running only",
                             "kick": "kicking only", "both": "running and kicking"}},
    "team_a": {"Description": "Real name of team A, the defending team."},
    "team_b": {"Description": "Real name of team B, the attacking team."},
    "rank_a": {"Description": "Objective rank of team A in the stimulus set's standings "
                              "(1 = best)."},
    "rank_b": {"Description": "Objective rank of team B (1 = best)."},
    "choice": {"Description": "Answer to 'Which team played more aptly and skilfully?'",
               "Levels": {"A": "team A (defenders)", "B": "team B (attackers)"}},
    "grade_a": {"Description": "Grade of team A, 0 (pitifully poor skill) to 12 (exceedingly "
                               "adept)."},
    "grade_b": {"Description": "Grade of team B, 0 to 12."},
    "reviews": {"Description": "How often the participant watched the clip again."},
    "rt_choice_s": {"Description": "Time from the choice question's onset to the answer.",
                    "Units": "s"},
    "rt_grade_a_s": {"Description": "Time from the grade screen's onset for team A to the "
                                    "confirmed grade.", "Units": "s"},
    "rt_grade_b_s": {"Description": "Same for team B.", "Units": "s"},
    "device_choice": {"Description": "How the choice was given: keys (A/B) or mouse (click)."},
    "device_grade_a": {"Description": "How grade A was last set: mouse (slider) or keys."},
    "device_grade_b": {"Description": "How grade B was last set: mouse or keys."},
    "clip_onset_s": {"Description": "Flip time of the clip's first frame (first viewing), "
                                    "seconds since the run started.", "Units": "s"},
    "clip_onset_utc": {"Description": "Wall-clock time of the clip's first frame, ISO 8601 UTC."},
    "clip_duration_s": {"Description": "Measured time from the first to the last flip of the "
                                       "first viewing.", "Units": "s"},
    "frames_expected": {"Description": "Frames of the clip file (manifest)."},
    "frames_shown": {"Description": "Distinct video frames that reached the screen in the first "
                                    "viewing (frame-locked player: equals frames_expected)."},
    "frames_dropped": {"Description": "frames_expected - frames_shown."},
    "flips": {"Description": "Screen flips during the first viewing."},
    "stimulus_file": {"Description": "Clip file, relative to the stimulus set folder."},
    "stimulus_sha256": {"Description": "sha256 of the clip file (checked before the session)."},
    "trial_start_utc": {"Description": "Start of the trial (ready screen), ISO 8601 UTC."},
    "trial_end_utc": {"Description": "End of the trial (last grade confirmed), ISO 8601 UTC."},
    "run": {"Description": "1 for the first start of the session, 2.. after each --resume."},
    "simulated": {"Description": "1 if a simulated participant answered (--simulate), else 0."},
    "speed": {"Description": "Playback speed factor (1 = native 20 frames per second; tests "
                             "use more)."},
    "interruptions": {"Description": "How often Esc was pressed in this trial and the quit "
                                     "declined (the times of that screen include the pause)."},
    "frames_late": {"Description": "Late flips in the first viewing: flips on which the frame on "
                                   "screen was not the scheduled one because the next frame was not "
                                   "decoded in time (0 = every frame on schedule; frames.csv late)."},
    "max_flip_interval_ms": {"Description": "Longest interval between two flips of the first "
                                            "viewing (one refresh period when all is well).",
                             "Units": "ms"},
    "refresh_hz": {"Description": "Refresh rate of the frame schedule: the measured rate where "
                                  "vsync paces the flips, else the nominal --refresh-hz.",
                   "Units": "Hz"},
    "procedure": {"Description": "2ifc and yesno studies: the procedure that chose the trial; "
                                 "empty for practice trials and in rating studies.",
                  "Levels": {"constant": "method of constant stimuli",
                             "staircase": "PsychoPy's StairHandler (MultiStairHandler)",
                             "quest_plus": "QUEST+ (PsychoPy's QuestPlusHandler)"}},
    "axis": {"Description": "The axis the procedure varies: detail (share of the full "
                            "animation, 0 ... 1) or fps (clip frames per second)."},
    "intensity": {"Description": "The test clip's level on the axis (e.g. detail 0.6)."},
    "distance": {"Description": "abs(reference - intensity): what the psychometric function is "
                                "of (0 = the reference itself)."},
    "stair_id": {"Description": "The handler: the condition, or condition/k for the k-th of "
                                "several interleaved staircases."},
    "test_interval": {"Description": "2ifc: which clip was the test clip, 1 (first) or 2 "
                                     "(second); empty in yesno."},
    "response": {"Description": "The answer as the procedure took it: 2ifc 1 = correct (the "
                                "reference clip chosen), 0 = wrong; yesno 1 = reduced, "
                                "0 = complete."},
    "estimate": {"Description": "The running threshold estimate after this trial, as a "
                                "distance: staircase, the mean of the last reversals (empty "
                                "before the first); QUEST+, the posterior estimate; constant, "
                                "empty."},
    "answer": {"Description": "The answer as given on screen: 2ifc 1 or 2 (the clip chosen as "
                              "the more natural), yesno complete or reduced; empty in rating "
                              "studies."},
    "rt_answer_s": {"Description": "Time from the answer screen's onset to the answer.",
                    "Units": "s"},
    "device_answer": {"Description": "How the answer was given: keys or mouse (click)."},
    "confidence": {"Description": "Confidence rating after the answer, 1 (guessing) to the "
                                  "study's confidence_points (sure); empty without "
                                  "[task] confidence = true."},
    "rt_confidence_s": {"Description": "Time from the confidence screen's onset to the rating.",
                        "Units": "s"},
}


#: The BIDS TaskDescription of the 2ifc and yesno tasks (docs/session.md).
TASK_DESCRIPTIONS = {
    "2ifc": "Watch two clips of the same scene of simulated soccer, one after the other (one at "
            "the reference level of animation, one at the test level, in random order), then "
            "say in which the players moved more naturally.",
    "yesno": "Watch one clip of simulated soccer, then say whether its animation was complete "
             "or reduced.",
}


def bids_sidecar(session: str, task: str = defaults.TASK, kind: str = "rating") -> dict:
    """The BIDS sidecar; ``kind``: the study's task (rating, 2ifc, yesno)."""
    side = {"TaskName": task,
            "TaskDescription": TASK_DESCRIPTIONS.get(kind) or
                               "Watch a 20 s clip of simulated soccer (team A defends, team B "
                               "attacks), optionally watch again, choose the more apt and "
                               "skilful team, grade both teams 0-12.",
            "Session": session}
    side.update({c: COLUMN_DESCRIPTIONS[c] for c in TRIAL_COLUMNS})
    return side
