"""A participant's data folder: written so that a crash or a power cut never costs an answer.

- ``trials.csv``: one row per finished trial, appended with a single ``write`` and ``fsync``-ed the
  moment the trial ends (the header is fsync-ed when the folder is made). A row cut short by a
  crash (no final newline) is moved to ``trials.csv.partial`` on resume and the trial shown again.
- ``frames.csv``: every flip of every clip presentation, appended and fsync-ed after the trial row.
- ``session.json``, ``debrief.json``, the BIDS sidecar: written atomically (temporary file, fsync,
  rename, fsync of the folder), so a reader sees the old or the new version, never half of one.
- A participant folder is created with ``mkdir`` (fails if it exists): existing data is never
  overwritten; continuing needs ``--resume``.
"""
from __future__ import annotations

import csv
import io
import json
import os
from pathlib import Path

from experiment import defaults
from experiment.errors import SessionError

#: Columns of trials.csv, in order (docs/trials.md explains each).
TRIAL_COLUMNS: tuple[str, ...] = (
    "participant", "session", "trial", "phase", "phase_trial", "sequence_id", "condition",
    "team_a", "team_b", "rank_a", "rank_b", "choice", "grade_a", "grade_b", "reviews",
    "rt_choice_s", "rt_grade_a_s", "rt_grade_b_s", "device_choice", "device_grade_a",
    "device_grade_b",
    "clip_onset_s", "clip_onset_utc", "clip_duration_s", "frames_expected", "frames_shown",
    "frames_dropped", "flips", "stimulus_file", "stimulus_sha256", "trial_start_utc",
    "trial_end_utc", "run", "simulated", "speed", "interruptions",
)

#: Columns of frames.csv.
FRAME_COLUMNS: tuple[str, ...] = (
    "participant", "trial", "run", "viewing", "flip", "flip_time_s", "pts_s", "video_frame",
    "new_frame",
)


def _fsync_dir(folder: Path) -> None:
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _csv_line(values) -> bytes:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(values)
    return buf.getvalue().encode("utf-8")


def append_durable(path: Path, data: bytes) -> None:
    """Append bytes with one write, then fsync: on disk before this returns."""
    fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    try:
        view = memoryview(data)
        while view:
            n = os.write(fd, view)
            view = view[n:]
        os.fsync(fd)
    finally:
        os.close(fd)


def write_json_atomic(path: Path, obj) -> None:
    """Write JSON to a temporary file, fsync, rename over ``path``, fsync the folder."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", encoding="utf-8") as fh:
        json.dump(obj, fh, indent=2, ensure_ascii=False, default=str)
        fh.write("\n")
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)
    _fsync_dir(path.parent)


class SessionStore:
    """The files of one participant folder ``DATA_DIR/<participant>/``."""

    def __init__(self, folder: Path | str):
        self.folder = Path(folder)
        self.trials_path = self.folder / defaults.TRIALS_FILE
        self.frames_path = self.folder / defaults.FRAMES_FILE
        self.session_path = self.folder / defaults.SESSION_FILE
        self.debrief_path = self.folder / defaults.DEBRIEF_FILE

    # --- creating / opening ----------------------------------------------------------------
    def create(self) -> None:
        """Make the folder and the file headers; refuse if the folder exists."""
        self.folder.parent.mkdir(parents=True, exist_ok=True)
        try:
            os.mkdir(self.folder)
        except FileExistsError:
            raise SessionError(
                f"{self.folder}: this participant already has data; nothing was changed. Use "
                f"--resume to continue that session, or choose another participant ID") from None
        append_durable(self.trials_path, _csv_line(TRIAL_COLUMNS))
        append_durable(self.frames_path, _csv_line(FRAME_COLUMNS))
        _fsync_dir(self.folder)
        _fsync_dir(self.folder.parent)

    def exists(self) -> bool:
        return self.folder.exists()

    def repair(self) -> str | None:
        """Cut a trailing partial row (from a crash mid-write) off trials.csv and frames.csv.

        The cut bytes are kept in ``<file>.partial``. Returns a note for session.json, or None.
        """
        notes = []
        for path in (self.trials_path, self.frames_path):
            if not path.is_file():
                continue
            data = path.read_bytes()
            if not data or data.endswith(b"\n"):
                continue
            cut = data.rfind(b"\n") + 1
            append_durable(path.with_name(path.name + ".partial"), data[cut:] + b"\n")
            with open(path, "r+b") as fh:
                fh.truncate(cut)
                fh.flush()
                os.fsync(fh.fileno())
            notes.append(f"{path.name}: cut {len(data) - cut} bytes of an unfinished row "
                         f"(kept in {path.name}.partial)")
        return "; ".join(notes) or None

    # --- trials ----------------------------------------------------------------------------
    def append_trial(self, row: dict) -> None:
        missing = [c for c in TRIAL_COLUMNS if c not in row]
        if missing:
            raise ValueError(f"trial row lacks {missing}")
        append_durable(self.trials_path, _csv_line(row[c] for c in TRIAL_COLUMNS))

    def append_frames(self, rows: list[dict]) -> None:
        if rows:
            append_durable(self.frames_path,
                           b"".join(_csv_line(r[c] for c in FRAME_COLUMNS) for r in rows))

    def read_trials(self) -> list[dict]:
        """Rows of trials.csv as dicts of strings (complete rows only)."""
        if not self.trials_path.is_file():
            return []
        with open(self.trials_path, newline="", encoding="utf-8") as fh:
            text = fh.read()
        if text and not text.endswith("\n"):
            text = text[: text.rfind("\n") + 1]
        rows = list(csv.DictReader(io.StringIO(text)))
        header = text.split("\n", 1)[0].split(",") if text else []
        if header and tuple(header) != TRIAL_COLUMNS:
            raise SessionError(f"{self.trials_path}: line 1: unexpected header (not written by "
                               f"this version of `vrc session run`)")
        return rows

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
    def write_bids(self, participant: str, session: str, task: str = defaults.TASK) -> Path:
        """``sub-<ID>_task-<task>_beh.tsv`` (n/a for empty cells) and its JSON sidecar."""
        rows = self.read_trials()
        stem = f"sub-{participant}_task-{task}_beh"
        tsv = self.folder / f"{stem}.tsv"
        tmp = tsv.with_name(tsv.name + ".tmp")
        with open(tmp, "w", encoding="utf-8", newline="") as fh:
            fh.write("\t".join(TRIAL_COLUMNS) + "\n")
            for r in rows:
                fh.write("\t".join((str(r[c]).replace("\t", " ") if r[c] != "" else "n/a")
                                   for c in TRIAL_COLUMNS) + "\n")
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, tsv)
        write_json_atomic(self.folder / f"{stem}.json", bids_sidecar(session, task))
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
                                    "viewing (counted by presentation timestamp)."},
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
}


def bids_sidecar(session: str, task: str = defaults.TASK) -> dict:
    side = {"TaskName": task,
            "TaskDescription": "Watch a 20 s clip of simulated soccer (team A defends, team B "
                               "attacks), optionally watch again, choose the more apt and "
                               "skilful team, grade both teams 0-12.",
            "Session": session}
    side.update({c: COLUMN_DESCRIPTIONS[c] for c in TRIAL_COLUMNS})
    return side
