"""Read the sessions' ``trials.csv`` files and the teams' objective ranks into tidy tables.

Every check that can fail on a user's file raises :class:`analysis.errors.AnalysisError` with the
file, the line (line 1 is the header, so the first trial is line 2) and what was expected.
"""
from __future__ import annotations

import csv
import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from analysis import defaults, sets
from analysis.errors import AnalysisError
from analysis.study import condition_names, grade_range, procedure_of, study_for_file, task_of
from formats.manifest import manifest_content_sha256
from formats.trials import PROCEDURE_COLUMNS, missing_columns
from formats.cells import FORMULA_START, unescape_cell
from formats.files import sha256_file


@dataclass
class Ranks:
    """The teams' objective skill.

    Attributes
    ----------
    table : pandas.DataFrame
        One row per team: ``team``, ``rank`` (1 = best), ``skill`` (= number of teams + 1 - rank,
        so that a larger number means a better team) and whatever else the source gave
        (games, wins, goals_for, goals_against, points, ...).
    source : str
        The file the ranks came from.
    sequences : pandas.DataFrame or None
        The stimulus set's sequences (``sequence_id``, ``attacker``, ``defender``, ranks) when the
        ranks came from a manifest, else None.
    manifest_sha256, content_sha256 : str or None
        The set's identity when the ranks came from a manifest (as session.json records it:
        the file's sha256, and that of its content without ``created``), else None.
    manifest : dict or None
        The manifest itself (from a stimulus set).
    """

    table: pd.DataFrame
    source: str
    sequences: pd.DataFrame | None = None
    manifest_sha256: str | None = None
    content_sha256: str | None = None
    manifest: dict | None = None

    def rank_of(self) -> dict[str, int]:
        return dict(zip(self.table["team"], self.table["rank"].astype(int)))

    def skill_of(self) -> dict[str, float]:
        return dict(zip(self.table["team"], self.table["skill"].astype(float)))


@dataclass
class TrialData:
    """All participants' trials after the checks of :func:`load_trials`.

    Attributes
    ----------
    trials : pandas.DataFrame
        Main trials only, one row per trial, with the columns of trials.csv plus ``rank_a``,
        ``rank_b``, ``skill_a``, ``skill_b``, ``grade_mean`` (mean of the two grades, the paper's
        dependent variable), ``source_file`` and ``source_line``.
    n_practice : int
        Practice rows that were read and left out.
    files : list of dict
        ``{"participant", "path", "sha256", "rows"}`` per file read.
    excluded : dict
        participant -> reason, for participants left out on request (``--exclude``).
    notes : list of str
        Things the report must mention (e.g. a folder name that differs from the participant ID).
    unreadable : dict
        participant folder -> why its trials.csv could not be read (left out, and named).
    sources : dict
        participant -> "lab" (`vrc session run`, `vrc simulate`) or "online" (`vrc online
        serve`: its trials.csv has ``source = online``).
    task, procedure : dict, dict or None
        The studies' ``[task]`` and ``[procedure]`` (docs/study.md; every file's study must have
        the same task kind): ``{"kind": "rating"}`` and None for the paper's rating task.
    grades : tuple of float
        (lowest, highest) grade of the studies' scales (the paper's 0..12 by default); the
        figures' axes and labels use it.
    participants : list of str
        Every participant read and not excluded, also those without any main trial (an aborted
        session), so that none is lost without a word.
    other_sets : dict
        participant -> how its recorded stimulus set differs from --stimuli (only with
        ``allow_other_sets``; otherwise such sessions are refused).
    """

    trials: pd.DataFrame
    n_practice: int
    files: list[dict] = field(default_factory=list)
    excluded: dict[str, str] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    participants: list[str] = field(default_factory=list)
    unreadable: dict[str, str] = field(default_factory=dict)
    sources: dict[str, str] = field(default_factory=dict)
    grades: tuple[float, float] = (float(defaults.GRADE_MIN), float(defaults.GRADE_MAX))
    other_sets: dict[str, str] = field(default_factory=dict)
    task: dict = field(default_factory=lambda: {"kind": "rating"})
    procedure: dict | None = None


def _read_csv(path: Path) -> pd.DataFrame:
    """Read a CSV as strings (we validate types ourselves, to name the bad line)."""
    try:
        with open(path, newline="", encoding="utf-8-sig") as fh:
            reader = csv.reader(fh)
            try:
                rows = list(reader)
            except csv.Error as exc:       # e.g. a field over csv's size limit: a damaged file
                raise AnalysisError(f"{path}, line {reader.line_num}: not a readable CSV row "
                                    f"({exc}; a trials.csv field is never that long)") from None
    except UnicodeDecodeError as exc:
        raise AnalysisError(f"{path}: not a readable CSV file ({exc})") from None
    if rows:
        width = len(rows[0])
        for i, r in enumerate(rows[1:], start=2):
            if r and len(r) != width:
                raise AnalysisError(f"{path}, line {i}: {len(r)} fields, the header has {width} "
                                    f"(a row cut short, e.g. by a crash?)")
    try:
        df = pd.read_csv(path, dtype=str, keep_default_na=False, skipinitialspace=True,
                         encoding="utf-8-sig")
    except pd.errors.EmptyDataError:
        raise AnalysisError(f"{path}: the file is empty (expected a header line and rows)") from None
    except (pd.errors.ParserError, UnicodeDecodeError) as exc:
        raise AnalysisError(f"{path}: not a readable CSV file ({str(exc).strip()})") from None
    df.columns = [str(c).strip() for c in df.columns]
    # Text cells were escaped against spreadsheet formulas ("'=..."); older files read as they
    # are. Numbers never begin with a quote, so every column can be read back this way.
    for col in df.columns:
        if df[col].str.startswith("'").any():
            df[col] = df[col].map(unescape_cell)
    return df


def escape_text(df: pd.DataFrame) -> pd.DataFrame:
    """``df`` for a CSV file a spreadsheet may open: text cells that begin with ``= + - @``,
    a tab, CR or ``'`` get a leading ``'`` (OWASP); numbers, also ``-0.5`` as text, stay."""
    def esc(v):
        if not isinstance(v, str) or not v.startswith(FORMULA_START):
            return v
        try:
            float(v)
            return v                          # a number: a statistic, never a formula
        except ValueError:
            return "'" + v
    out = df.copy()
    for col in out.columns:
        if out[col].dtype == object or pd.api.types.is_string_dtype(out[col]):
            out[col] = out[col].map(esc)
    return out


# --- ranks --------------------------------------------------------------------------------------

def _finish_ranks(table: pd.DataFrame, source: str) -> pd.DataFrame:
    if table.empty:
        raise AnalysisError(f"{source}: no teams listed")
    dup = table["team"][table["team"].duplicated()]
    if len(dup):
        raise AnalysisError(f"{source}: team {dup.iloc[0]!r} is listed twice")
    ranks = pd.to_numeric(table["rank"], errors="coerce")
    bad = ranks.isna() | (ranks < 1) | (ranks != np.round(ranks))
    if bad.any():
        i = int(np.flatnonzero(bad.to_numpy())[0])
        raise AnalysisError(f"{source}: team {table['team'].iloc[i]!r} has rank "
                            f"{table['rank'].iloc[i]!r}; expected a whole number >= 1 (1 = best)")
    table = table.copy()
    table["rank"] = ranks.astype(int)
    table["skill"] = (len(table) + 1 - table["rank"]).astype(float)
    for col in ("games", "wins", "draws", "losses", "goals_for", "goals_against", "points"):
        if col in table.columns:
            table[col] = pd.to_numeric(table[col], errors="coerce")
    return table.sort_values(["rank", "team"]).reset_index(drop=True)


def read_teams_csv(path: str | Path) -> Ranks:
    """Read ``teams.csv`` (columns ``team, rank``; more columns allowed)."""
    path = Path(path)
    if not path.is_file():
        raise AnalysisError(f"{path}: teams file not found")
    df = _read_csv(path)
    missing = [c for c in ("team", "rank") if c not in df.columns]
    if missing:
        raise AnalysisError(f"{path}: missing column(s) {', '.join(missing)}; "
                            f"expected at least 'team,rank' (rank 1 = best)")
    df["team"] = df["team"].str.strip()
    for i, t in enumerate(df["team"]):
        if not t:
            raise AnalysisError(f"{path}, line {i + 2}: empty team name")
    return Ranks(_finish_ranks(df, str(path)), str(path))


def read_stimulus_set(stimuli_dir: str | Path) -> Ranks:
    """Ranks and sequences from a stimulus set's ``manifest.json`` (its ``teams`` list)."""
    d = Path(stimuli_dir)
    mpath = d / "manifest.json"
    if not mpath.is_file():
        raise AnalysisError(f"{mpath}: not found; --stimuli must name a stimulus set folder "
                            f"(made by 'vrc stimuli build')")
    raw = mpath.read_bytes()
    try:
        manifest = json.loads(raw.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise AnalysisError(f"{mpath}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    except json.JSONDecodeError as exc:
        raise AnalysisError(f"{mpath}: not valid JSON (line {exc.lineno}: {exc.msg})") from None
    if not isinstance(manifest, dict):
        raise AnalysisError(f"{mpath}: expected a JSON object (a stimulus set's manifest)")
    teams = manifest.get("teams")
    if not isinstance(teams, list) or not teams:
        raise AnalysisError(f"{mpath}: no 'teams' list (expected [{{'team': ..., 'rank': ...}}, ...])")
    for i, t in enumerate(teams):
        if not isinstance(t, dict) or "team" not in t or "rank" not in t:
            raise AnalysisError(f"{mpath}: teams[{i}] lacks 'team' or 'rank'")
    table = pd.DataFrame(teams)
    table["team"] = table["team"].astype(str)
    ranks = _finish_ranks(table, str(mpath))
    seqs = manifest.get("sequences") or []
    seq_table = None
    if seqs:
        seq_table = pd.DataFrame(seqs)
        need = ("sequence_id", "attacker", "defender")
        missing = [c for c in need if c not in seq_table.columns]
        if missing:
            raise AnalysisError(f"{mpath}: sequences lack {', '.join(missing)}")
        seq_table = seq_table.astype({"sequence_id": str, "attacker": str, "defender": str})
    return Ranks(ranks, str(mpath), seq_table, manifest_sha256=hashlib.sha256(raw).hexdigest(),
                 content_sha256=manifest_content_sha256(manifest), manifest=manifest)



def read_ranks(teams: str | Path | None = None, stimuli: str | Path | None = None) -> Ranks:
    """Ranks from exactly one of ``teams`` (teams.csv) or ``stimuli`` (a stimulus set folder)."""
    if (teams is None) == (stimuli is None):
        raise AnalysisError("give the teams' ranks with exactly one of --teams teams.csv or --stimuli DIR")
    return read_teams_csv(teams) if teams is not None else read_stimulus_set(stimuli)


# --- trials -------------------------------------------------------------------------------------

def find_trial_files(data_dir: str | Path) -> list[Path]:
    """``DATA_DIR/<participant>/trials.csv`` for every participant folder (sorted by name)."""
    d = Path(data_dir)
    if not d.is_dir():
        raise AnalysisError(f"{d}: data directory not found")
    if (d / defaults.TRIALS_FILE).is_file():
        # One participant's folder given directly.
        return [d / defaults.TRIALS_FILE]
    files = sorted(p for p in d.glob(f"*/{defaults.TRIALS_FILE}")
                   if p.is_file() and _openable(p))
    if not files:
        bad = unreadable_participants(d)
        more = ("; " + "; ".join(f"{k}: {v}" for k, v in bad.items())) if bad else ""
        raise AnalysisError(f"{d}: no participant data found (expected {d}/<participant>/"
                            f"{defaults.TRIALS_FILE}){more}")
    return files


def _openable(path: Path) -> bool:
    try:
        with open(path, "rb"):
            return True
    except OSError:
        return False


def unreadable_participants(data_dir: str | Path) -> dict[str, str]:
    """Participant folders (with a session.json or a trials.csv entry) whose trials.csv cannot
    be read: folder name -> the reason. They are listed, never dropped without a word."""
    d = Path(data_dir)
    out: dict[str, str] = {}
    if not d.is_dir() or (d / defaults.TRIALS_FILE).is_file():
        return out
    for sub in sorted(p for p in d.iterdir() if p.is_dir()):
        t = sub / defaults.TRIALS_FILE
        if not (sub / "session.json").is_file() and not t.exists():
            continue                     # not a participant folder
        if not t.exists():
            out[sub.name] = f"{t}: missing (the folder has a session.json but no trials)"
        elif not t.is_file():
            out[sub.name] = f"{t}: not a file"
        else:
            try:
                with open(t, "rb"):
                    pass
            except OSError as exc:
                out[sub.name] = f"{t}: cannot be read ({exc.strerror})"
    return out


def _line(i: int) -> int:
    """File line of data row ``i`` (the header is line 1)."""
    return int(i) + 2


def _check_file(path: Path, df: pd.DataFrame, rank_of: dict[str, int],
                conditions=defaults.CONDITIONS,
                grades=(defaults.GRADE_MIN, defaults.GRADE_MAX),
                task: str = "rating") -> pd.DataFrame:
    """Validate one trials.csv; return it with typed columns and ``source_line``.

    ``conditions`` and ``grades`` (min, max) are those of the study the file was collected
    under (:func:`analysis.study.study_for_file`; the paper's by default). A ``task`` other
    than "rating" (2ifc, yesno) has no choice or grades to check, shows a sequence more than
    once, and its main rows must carry the procedure's columns (:func:`_check_task_rows`)."""
    missing = missing_columns(df.columns, defaults.REQUIRED_COLUMNS)
    if missing:
        raise AnalysisError(f"{path}: missing column(s) {', '.join(missing)}; expected at least "
                            f"{','.join(defaults.REQUIRED_COLUMNS)}")
    if df.empty:
        raise AnalysisError(f"{path}: no trials (only a header)")
    df = df.copy()
    for col in ("participant", "phase", "sequence_id", "condition", "team_a", "team_b", "choice"):
        df[col] = df[col].astype(str).str.strip()
    df["source_file"] = str(path)
    df["source_line"] = [_line(i) for i in range(len(df))]
    _check_labels(path, df, rank_of, conditions)
    _check_numbers(path, df, grades, task)
    _check_duplicates(path, df, task)
    return df if task == "rating" else _check_task_rows(path, df, task)


def _fail(path: Path, i: int, msg: str):
    raise AnalysisError(f"{path}, line {_line(i)}: {msg}")


def _check_labels(path: Path, df: pd.DataFrame, rank_of: dict[str, int], conditions) -> None:
    """One participant per file; known phases, conditions and teams; two different teams."""
    ids = df["participant"]
    for i, v in enumerate(ids):
        if not v:
            _fail(path, i, "empty participant")
        if v != ids.iloc[0]:
            _fail(path, i, f"participant {v!r} differs from {ids.iloc[0]!r} on line 2 "
                           f"(one participant per trials.csv)")
    for i, v in enumerate(df["phase"]):
        if v not in defaults.PHASES:
            _fail(path, i, f"phase {v!r}; expected one of {', '.join(defaults.PHASES)}")
    for i, v in enumerate(df["condition"]):
        if v not in conditions:
            _fail(path, i, f"unknown condition {v!r}; expected one of {', '.join(conditions)}")
    for col in ("team_a", "team_b"):
        for i, v in enumerate(df[col]):
            if v not in rank_of:
                _fail(path, i, f"{col} {v!r} is not a team of the ranks file "
                               f"(known: {', '.join(sorted(rank_of))})")
    same = np.flatnonzero((df["team_a"] == df["team_b"]).to_numpy())
    if len(same):
        _fail(path, same[0], f"team_a and team_b are both {df['team_a'].iloc[same[0]]!r}")


def _check_numbers(path: Path, df: pd.DataFrame, grades, task: str) -> None:
    """The choice and the grades (rating task), the trial number and the reviews, typed in place."""
    if task != "rating":
        for col in ("grade_a", "grade_b"):       # no grades in a detection task
            df[col] = pd.to_numeric(df[col], errors="coerce").astype(float)
    for i, v in enumerate(df["choice"] if task == "rating" else ()):
        if v not in defaults.CHOICES:
            _fail(path, i, f"choice {v!r}; expected A or B")
    for col in ("grade_a", "grade_b") if task == "rating" else ():
        num = pd.to_numeric(df[col], errors="coerce")
        for i in np.flatnonzero((num.isna() | (num < grades[0]) | (num > grades[1]) |
                                 (num != np.round(num))).to_numpy())[:1]:
            _fail(path, i, f"{col} = {df[col].iloc[i]!r}; expected a whole number from "
                           f"{grades[0]:g} to {grades[1]:g} (the scale has no steps between)")
        df[col] = num.astype(float)
    if task != "rating":                         # a detection task may offer no review
        df["reviews"] = df["reviews"].replace("", "0")
    for col, lo in (("trial", 0), ("reviews", 0)):
        num = pd.to_numeric(df[col], errors="coerce")
        for i in np.flatnonzero((num.isna() | (num < lo) | (num != np.round(num))).to_numpy())[:1]:
            _fail(path, i, f"{col} = {df[col].iloc[i]!r}; expected a whole number >= {lo}")
        df[col] = num.astype(int)


def _check_duplicates(path: Path, df: pd.DataFrame, task: str) -> None:
    """The same trial number twice in a phase, or (rating) a main sequence x condition twice."""
    for keys, what in ((["phase", "trial"], "trial number"),
                       (["sequence_id", "condition"], "sequence and condition")
                       )[:1 if task != "rating" else 2]:
        sub = df if keys[0] == "phase" else df[df["phase"] == "main"]
        dup = sub.duplicated(keys, keep=False)
        if dup.any():
            rows = sub[dup]
            first = rows.groupby(keys, sort=False).head(2)
            a, b = first["source_line"].iloc[0], first["source_line"].iloc[1]
            vals = ", ".join(f"{k} {first[k].iloc[0]}" for k in keys)
            raise AnalysisError(f"{path}, line {b}: duplicated {what} ({vals}) already on line {a}")


#: The procedures' columns of trials.csv (docs/trials.md).
TASK_COLUMNS = PROCEDURE_COLUMNS
PROCEDURES = ("constant", "staircase", "quest_plus")


def _check_task_rows(path: Path, df: pd.DataFrame, task: str) -> pd.DataFrame:
    """The procedure's columns of a 2ifc / yesno file, typed; main rows must have them."""
    missing = [c for c in TASK_COLUMNS if c not in df.columns]
    if missing:
        raise AnalysisError(f"{path}: missing column(s) {', '.join(missing)}; a {task} study's "
                            f"trials.csv has the procedure's columns {', '.join(TASK_COLUMNS)} "
                            f"(docs/trials.md)")
    main = (df["phase"] == "main").to_numpy()
    raw = df[list(TASK_COLUMNS)].copy()          # the cells as written, for the messages
    for col in ("procedure", "axis", "stair_id"):
        df[col] = df[col].astype(str).str.strip()
    for col in ("intensity", "distance", "test_interval", "response", "estimate"):
        df[col] = pd.to_numeric(df[col].astype(str).str.strip().replace("", "nan"),
                                errors="coerce")
    checks = (
        ("procedure", ~df["procedure"].isin(PROCEDURES), "one of " + ", ".join(PROCEDURES)),
        ("axis", ~df["axis"].isin(("detail", "fps")), "detail or fps"),
        ("intensity", df["intensity"].isna(), "a number (the test clip's level)"),
        ("distance", df["distance"].isna() | (df["distance"] < 0), "a number >= 0"),
        ("stair_id", df["stair_id"] == "", "the staircase or condition"),
        ("response", ~df["response"].isin((0, 1)), "1 or 0"),
        ("test_interval", ~df["test_interval"].isin((1, 2)) if task == "2ifc"
         else pd.Series(False, index=df.index), "1 or 2 (2ifc)"),
    )
    for col, bad, expected in checks:
        rows = np.flatnonzero(bad.to_numpy() & main)
        if len(rows):
            i = rows[0]
            raise AnalysisError(f"{path}, line {_line(i)}: {col} = {raw[col].iloc[i]!r}; "
                                f"expected {expected}")
    return df


def task_trials(trials: pd.DataFrame) -> pd.DataFrame:
    """The tidy table of a 2ifc / yesno study's main trials, in trial order per participant.

    Columns: participant, condition (text), trial, sequence_id, procedure, axis, stair_id,
    intensity, distance, test_interval, response (0/1), estimate, ``correct`` (2ifc: the
    answer was right, = response; yesno: the answer was "reduced") and ``signal`` (the test
    clip was not the reference: distance > 0; yesno's signal trials)."""
    cols = ["participant", "condition", "trial", "sequence_id", *TASK_COLUMNS]
    t = trials[cols].copy()
    t["condition"] = t["condition"].astype(str)
    t["response"] = t["response"].astype(int)
    t["correct"] = t["response"]
    t["signal"] = t["distance"] > 1e-9
    return t.sort_values(["participant", "trial"]).reset_index(drop=True)


def load_trials(data_dir: str | Path, ranks: Ranks, exclude=(),
                allow_other_sets: bool = False) -> TrialData:
    """Read and check every participant's trials.csv under ``data_dir``.

    Parameters
    ----------
    data_dir : path
        Folder with one sub-folder per participant holding ``trials.csv``.
    ranks : Ranks
        From :func:`read_ranks`; teams not listed there are an error.
    exclude : iterable of str
        Participant IDs to leave out (each must exist in the data). A participant folder of
        that name is never opened (a damaged excluded file cannot stop the analysis); a file
        whose participant column names an excluded ID is left out too.
    allow_other_sets : bool
        With ranks from a stimulus set, sessions recorded on another set are refused unless
        this is given; then they are analysed and named (``TrialData.other_sets``).

    Returns
    -------
    TrialData
    """
    rank_of = ranks.rank_of()
    exclude = [str(e) for e in exclude]
    paths = find_trial_files(data_dir)
    folders = {p.parent.name for p in paths} | set(unreadable_participants(data_dir))
    paths = [p for p in paths if p.parent.name not in exclude]      # never opened
    checks = _check_sets(paths, ranks, allow_other_sets, exclude)
    frames, files, notes = [], [], []
    seen: dict[str, Path] = {}
    conditions: list[str] = []          # the studies' conditions, in study order
    scales: list[tuple[float, float]] = []
    tasks: list[tuple] = []             # (task, path, procedure) per file
    for path in paths:
        study, df = _read_file(path, ranks, rank_of, tasks)
        names = condition_names(study)
        pid = df["participant"].iloc[0]
        if pid in seen:
            raise AnalysisError(f"{path}: participant {pid!r} also has data in {seen[pid]}")
        seen[pid] = path
        if pid in exclude:
            continue
        conditions += [c for c in names if c not in conditions]
        scales.append(grade_range(study))
        if path.parent.name != pid and path.parent != Path(data_dir):
            notes.append(f"folder {path.parent.name!r} holds participant {pid!r} (from the file)")
        if checks.get(path) is not None and checks[path].verdict == sets.UNKNOWN \
                and ranks.manifest is not None:
            checks[path] = sets.compare_clips(df, ranks.manifest)
        files.append({"participant": pid, "path": str(path), "sha256": sha256_file(path), "rows": len(df)})
        frames.append(df)
    unknown = [e for e in exclude if e not in seen and e not in folders]
    if unknown:
        raise AnalysisError(f"--exclude {' '.join(unknown)}: no such participant in {data_dir} "
                            f"(participants: {', '.join(sorted(set(seen) | folders))})")
    excluded = {e: "excluded on request (--exclude)" for e in exclude}
    kept = {pid: path for pid, path in seen.items() if pid not in excluded}
    other, set_notes = _set_verdicts(checks, kept, ranks, allow_other_sets)
    notes.extend(set_notes)
    if not frames:
        raise AnalysisError(f"{data_dir}: no main trials left (all participants excluded)")
    all_rows = pd.concat(frames, ignore_index=True)
    data = _finish(data_dir, ranks, all_rows, files, excluded, notes, seen, conditions, scales,
                   other)
    data.task, _, data.procedure = tasks[0]
    return data


def _read_file(path: Path, ranks: Ranks, rank_of: dict, tasks: list) -> tuple[dict, pd.DataFrame]:
    """The study one trials.csv was collected under and the file, checked under it; every
    file must be of the first file's task (``tasks``: (task, path, procedure) per file read)."""
    study, _ = study_for_file(path, ranks.source)
    kind = task_of(study)["kind"]
    if tasks and kind != tasks[0][0]["kind"]:
        raise AnalysisError(f"{path}: a {kind} study, but {tasks[0][1]} was a "
                            f"{tasks[0][0]['kind']} study; analyse each study on its own")
    tasks.append((task_of(study), path, procedure_of(study)))
    return study, _check_file(path, _read_csv(path), rank_of, condition_names(study),
                              grade_range(study), kind)


def _check_sets(paths: list[Path], ranks: Ranks, allow: bool, exclude: list[str]) -> dict:
    """path -> :class:`analysis.sets.SetCheck` from each session.json (ranks from a stimulus
    set only). Sessions recorded on another set are refused here, before any trials.csv is
    parsed, unless ``allow``."""
    if ranks.manifest_sha256 is None:
        return {}
    checks, ids = {}, {}
    for path in paths:
        rec, ids[path] = sets.recorded_set(path)
        checks[path] = (sets.SetCheck(sets.UNKNOWN, "no set recorded in session.json")
                        if rec is None else
                        sets.compare_recorded(rec, Path(ranks.source), ranks.manifest_sha256,
                                              ranks.content_sha256))
    if not allow:
        _refuse_other({ids[p]: c for p, c in checks.items()
                       if c.verdict == sets.OTHER and ids[p] not in exclude}, ranks)
    return checks


def _refuse_other(other: dict, ranks: Ranks) -> None:
    if other:
        raise AnalysisError(
            f"participant(s) {', '.join(sorted(other))} saw another stimulus set than --stimuli "
            f"{Path(ranks.source).parent} (manifest sha256 {ranks.manifest_sha256[:12]}; "
            f"{sorted(other.items())[0][0]}: {sorted(other.items())[0][1].how}); analyse each "
            f"set on its own, or give --allow-other-sets to analyse them together (the report "
            f"names them)")


def _set_verdicts(checks: dict, seen: dict, ranks: Ranks, allow: bool) -> tuple[dict, list]:
    """participant -> how its set differs (analysed with ``allow``), and the report's notes."""
    pid_of = {path: pid for pid, path in seen.items()}
    by = {v: {pid_of[p]: c.how for p, c in checks.items() if c.verdict == v and p in pid_of}
          for v in (sets.OTHER, sets.UNKNOWN)}
    if not allow:
        _refuse_other({p: sets.SetCheck(sets.OTHER, h) for p, h in by[sets.OTHER].items()}, ranks)
    notes = []
    if by[sets.OTHER]:
        notes.append(f"recorded on another stimulus set than {ranks.source}, analysed with it "
                     f"(--allow-other-sets): " + "; ".join(f"{p} ({h})" for p, h in
                                                           sorted(by[sets.OTHER].items())))
    if by[sets.UNKNOWN]:
        notes.append(f"stimulus set not recorded (older files), not checked against "
                     f"{ranks.source}: {', '.join(sorted(by[sets.UNKNOWN]))}")
    return dict(sorted(by[sets.OTHER].items())), notes


def _finish(data_dir, ranks: Ranks, all_rows: pd.DataFrame, files, excluded, notes, seen,
            conditions, scales, other) -> TrialData:
    """The main trials with ranks and skills, and the notes about the participants."""
    rank_of = ranks.rank_of()
    skill_of = ranks.skill_of()
    n_practice = int((all_rows["phase"] == "practice").sum())
    trials = all_rows[all_rows["phase"] == "main"].copy()
    if trials.empty:
        raise AnalysisError(f"{data_dir}: no main trials left (only practice trials or all excluded)")
    _check_sequences(trials, ranks)
    notes.extend(_compare_recorded_ranks(trials, rank_of, ranks.source))
    if "simulated" in trials.columns:
        sim = sorted(trials.loc[trials["simulated"].astype(str).str.strip().isin(["1", "True", "true"]),
                                "participant"].unique())
        if sim:
            notes.append(f"simulated observers (column simulated = 1), not people: {', '.join(sim)}")
    trials["rank_a"] = trials["team_a"].map(rank_of).astype(int)
    trials["rank_b"] = trials["team_b"].map(rank_of).astype(int)
    trials["skill_a"] = trials["team_a"].map(skill_of).astype(float)
    trials["skill_b"] = trials["team_b"].map(skill_of).astype(float)
    trials["grade_mean"] = (trials["grade_a"] + trials["grade_b"]) / 2.0
    trials["condition"] = pd.Categorical(trials["condition"], categories=conditions)
    trials = trials.sort_values(["participant", "trial"]).reset_index(drop=True)
    participants = sorted(p for p in seen if p not in excluded)
    unreadable = {k: v for k, v in unreadable_participants(data_dir).items() if k not in excluded}
    notes.extend(f"participant folder {k} left out: {v}" for k, v in unreadable.items())
    sources = _sources(all_rows, participants)
    n_online = sum(v == "online" for v in sources.values())
    notes.append(f"data sources: {len(sources) - n_online} lab session(s), {n_online} online "
                 f"session(s) (`vrc online serve`, column source = online)")
    if len(set(scales)) > 1:
        notes.append("the studies' grade scales differ (" + ", ".join(
            f"{a:g}-{b:g}" for a, b in sorted(set(scales))) + "): grades are analysed as recorded")
    grades = (min(a for a, _ in scales), max(b for _, b in scales))
    return TrialData(trials, n_practice, files, excluded, notes, participants,
                     unreadable=unreadable, sources=sources, grades=grades, other_sets=other)


def _sources(rows: pd.DataFrame, participants: list[str]) -> dict[str, str]:
    """participant -> "online" where its rows say source = online, else "lab"."""
    online = set()
    if "source" in rows.columns:
        online = set(rows.loc[rows["source"].astype(str).str.strip() == "online", "participant"])
    return {p: "online" if p in online else "lab" for p in participants}


def _compare_recorded_ranks(trials: pd.DataFrame, rank_of: dict, source: str) -> list[str]:
    """The session records the ranks it knew (rank_a, rank_b); say so if they differ from ours."""
    if not {"rank_a", "rank_b"} <= set(trials.columns):
        return []
    diff = 0
    for col, team in (("rank_a", "team_a"), ("rank_b", "team_b")):
        rec = pd.to_numeric(trials[col], errors="coerce")
        diff += int((rec.notna() & (rec != trials[team].map(rank_of))).sum())
    if not diff:
        return []
    return [f"{diff} rank value(s) recorded in trials.csv (rank_a/rank_b) differ from {source}; "
            f"the analysis uses {source}"]


def _check_sequences(trials: pd.DataFrame, ranks: Ranks) -> None:
    """A sequence always shows the same two teams (and the manifest's teams when there is one)."""
    if ranks.sequences is not None:
        known = {r.sequence_id: (r.defender, r.attacker) for r in ranks.sequences.itertuples()}
        for r in trials.itertuples():
            if r.sequence_id not in known:
                raise AnalysisError(f"{r.source_file}, line {r.source_line}: sequence "
                                    f"{r.sequence_id!r} is not in {ranks.source}")
            if (r.team_a, r.team_b) != known[r.sequence_id]:
                d, a = known[r.sequence_id]
                raise AnalysisError(f"{r.source_file}, line {r.source_line}: sequence "
                                    f"{r.sequence_id} shows team_a {r.team_a!r}, team_b {r.team_b!r}; "
                                    f"{ranks.source} says defender (A) {d!r}, attacker (B) {a!r}")
        return
    first: dict[str, tuple] = {}
    for r in trials.itertuples():
        pair = (r.team_a, r.team_b)
        if r.sequence_id not in first:
            first[r.sequence_id] = (pair, r.source_file, r.source_line)
        elif first[r.sequence_id][0] != pair:
            p0, f0, l0 = first[r.sequence_id]
            raise AnalysisError(f"{r.source_file}, line {r.source_line}: sequence {r.sequence_id} "
                                f"shows {pair[0]} vs {pair[1]}, but {f0}, line {l0} has "
                                f"{p0[0]} vs {p0[1]}")
