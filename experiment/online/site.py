"""`vrc online build`: a static jsPsych site from a verified stimulus set.

The site (``SITE/``) holds everything the browser needs and nothing from the internet:

- ``index.html``; ``config.js`` (the trial pool, the texts, the procedure's settings, the
  simulated participant's model); ``site.json`` (what was built from what, with versions);
- ``lib/`` jsPsych and its official plugins, copied from ``node_modules`` (``npm ci``);
- ``app/`` the page's own code (experiment/online/web);
- ``stimuli/manifest.json`` and ``stimuli/videos/*.mp4``: the stimulus set, byte for byte (the
  data server checks every clip against the manifest again when it starts).

The trial order is not stored: the page derives it from the participant ID exactly as the lab
does (web/design.js, a port of experiment/design.py and numpy's generator). With ``jatos`` a
JATOS study archive ``SITE.jzip`` is written beside the site.
"""
from __future__ import annotations

import json
import re
import shutil
import uuid
import zipfile
from dataclasses import asdict, is_dataclass
from datetime import datetime, timezone
from pathlib import Path

from experiment import defaults as lab
from experiment.errors import SessionError
from experiment.online import defaults
from experiment.stimset import StimulusSet, load_stimulus_set, sha256_file
from experiment.study import (anchors, grade_range, session_setting, simulated_condition_effect,
                              study_of)

#: The lab's colour names (experiment/screens.py; kept equal by tests/test_online_site.py).
BASIC_COLOURS = {"red": (208, 42, 31), "blue": (31, 95, 208), "yellow": (230, 210, 40),
                 "green": (40, 160, 60), "orange": (240, 140, 20), "purple": (130, 50, 170),
                 "pink": (240, 130, 180), "cyan": (80, 200, 230), "white": (240, 240, 240),
                 "black": (20, 20, 20), "grey": (128, 128, 128), "brown": (120, 70, 30)}
WEB_FILES = ("app.js", "design.js", "numpy_random.js", "procedures.js", "simulate.js",
             "tasks.js", "ziggurat.js", "style.css")
SITE_FILE = "site.json"


def colour_name(hex_colour: str, texts: dict) -> str:
    """The nearest basic colour name of '#rrggbb' in the texts' language (as the lab names it)."""
    h = hex_colour.lstrip("#")
    rgb = tuple(int(h[i:i + 2], 16) for i in (0, 2, 4))
    best = min(BASIC_COLOURS, key=lambda n: sum((a - b) ** 2 for a, b in zip(rgb, BASIC_COLOURS[n])))
    return texts.get("colours", {}).get(best, best)


def load_texts(lang: str) -> dict:
    """The lab's texts of ``lang`` (experiment/texts: ui.json + instructions.txt) with the
    online-only texts under ``"online"``. Two lab texts change (docs/online.md): online.json's
    ``end`` replaces the lab's (which asks the participant to tell the experimenter), and its
    ``instructions_replace`` pairs the instructions' Esc line (online: close the page)."""
    if lang not in lab.LANGS:
        raise SessionError(f"--lang {lang!r}: texts exist for {', '.join(lab.LANGS)}")
    base = Path(lab.__file__).resolve().parent / "texts" / lang
    texts = _read_json(base / "ui.json")
    texts["instructions"] = (base / "instructions.txt").read_text(encoding="utf-8").strip()
    online = _read_json(defaults.TEXTS_DIR / lang / "online.json")
    texts["lab_end"] = texts.get("end")
    texts["lab_instructions"] = texts["instructions"]
    texts["end"] = online.pop("end")
    for old, new in online.pop("instructions_replace", []):   # the lab's Esc line: no Esc online
        texts["instructions"] = texts["instructions"].replace(old, new)
    texts["online"] = online
    return texts


def _read_json(path: Path) -> dict:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise SessionError(f"{path}: missing") from None
    except json.JSONDecodeError as exc:
        raise SessionError(f"{path}: line {exc.lineno}: not valid JSON ({exc.msg})") from None


def _study_dict(study_file: Path | None, sset: StimulusSet) -> dict:
    """The study as the lab reads it (experiment.study): from --study, else the set's own
    (its manifest's settings.study; the paper's for an older set)."""
    if study_file is None:
        return sset.study
    from formats.errors import FormatError
    from formats.study import load_study      # experiment does not import stimuli
    try:
        study = load_study(study_file)
    except FormatError as exc:
        raise SessionError(str(exc)) from None
    d = study.to_dict() if hasattr(study, "to_dict") else (
        asdict(study) if is_dataclass(study) else dict(study))
    return study_of({"settings": {"study": d}}, str(study_file))


def _package_version(pkg_dir: Path) -> str:
    try:
        return str(json.loads((pkg_dir / "package.json").read_text())["version"])
    except (OSError, ValueError, KeyError):
        return "?"


def _libraries(node_modules: Path) -> dict[str, tuple[Path, str]]:
    """npm package -> (its browser bundle, version); SessionError naming what is missing."""
    out = {}
    for pkg, _name in defaults.JSPSYCH_PACKAGES.items():
        d = node_modules / pkg
        bundle = d / "dist" / "index.browser.min.js"
        if not bundle.is_file():
            raise SessionError(f"{bundle}: missing; install the page's libraries with `npm ci` in "
                               f"{defaults.ROOT} (scripts/setup.sh does it), or point "
                               f"VRC_NODE_MODULES at a node_modules folder that has {pkg}")
        out[pkg] = (bundle, _package_version(d))
    major = out["jspsych"][1].split(".")[0]
    if major != str(defaults.JSPSYCH_MAJOR):
        raise SessionError(f"{node_modules / 'jspsych'}: jsPsych {out['jspsych'][1]}, the page needs "
                           f"{defaults.JSPSYCH_MAJOR}.x (package.json pins it; run `npm ci`)")
    return out


def site_config(sset: StimulusSet, *, lang: str, study: dict | None, seed: int, practice: int,
                break_every: int, mode: str, completion_url: str | None) -> dict:
    """What config.js holds (see the module docstring)."""
    texts = load_texts(lang)
    study = study if study is not None else sset.study
    grade_min, grade_max = grade_range(study)                       # as the lab's session
    texts["anchor_low"], texts["anchor_high"] = anchors(study, texts)
    pool = sorted(sset.clips, key=lambda c: (c.sequence_id, c.condition))   # the lab's pool order
    n_main = len(pool)
    if practice > n_main:
        raise SessionError(f"--practice {practice}: the stimulus set has only {n_main} clips")
    colours = sset.colours
    cname = {t: colour_name(colours[t], texts) for t in ("A", "B")}
    roles = {t: texts[f"team_{t.lower()}_role"].format(colour=cname[t]) for t in ("A", "B")}
    texts["instructions"] = texts["instructions"].format(
        colour_a=cname["A"], colour_b=cname["B"], n_practice=practice, n_main=n_main,
        clip_s=f"{max(c.frames / c.fps for c in pool):.0f}")
    manifest_sha = sset.manifest_sha256
    task = _task_config(sset, study, seed, practice, lang, pool, texts)
    return {
        "format": defaults.SITE_FORMAT, "format_version": defaults.SITE_FORMAT_VERSION,
        "site_id": manifest_sha[:16] + f"-{seed}-{practice}", "mode": mode, "lang": lang,
        "texts": texts, "experiment_seed": int(seed), "practice": int(practice),
        "break_every": int(break_every), "ready_s": lab.READY_S, "grade_min": grade_min,
        "grade_max": grade_max, "max_reviews": lab.MAX_REVIEWS,
        "min_frame_share": lab.MIN_FRAME_SHARE, "colours": colours,
        "role_a": roles["A"], "role_b": roles["B"],
        "grade_text_a": texts["grade"].format(team=texts["team_a"], role=roles["A"]),
        "grade_text_b": texts["grade"].format(team=texts["team_b"], role=roles["B"]),
        "pool": [{"sequence_id": c.sequence_id, "condition": c.condition,
                  "file": "stimuli/" + c.file, "sha256": c.sha256, "frames": c.frames,
                  "fps": c.fps, "team_a": c.team_a, "team_b": c.team_b, "rank_a": c.rank_a,
                  "rank_b": c.rank_b} for c in pool],
        "pool_files": {"stimuli/" + c.file: c.file for c in pool},
        "n_teams": sset.n_teams, "manifest_sha256": manifest_sha,
        "participant_pattern": defaults.PARTICIPANT_PATTERN,
        "secret_header": defaults.SECRET_HEADER,
        "minimum_width": defaults.MINIMUM_WINDOW[0], "minimum_height": defaults.MINIMUM_WINDOW[1],
        "completion_url": completion_url, "study": study, "task": task,
        "sim": {"seed": lab.SIM_SEED, "grade_mean": lab.SIM_GRADE_MEAN,
                "observer_sd": lab.SIM_OBSERVER_SD, "skill_slope": lab.SIM_SKILL_SLOPE,
                "condition_effect": simulated_condition_effect(study),
                "scale_min": lab.GRADE_MIN, "scale_max": lab.GRADE_MAX,   # the model's own scale
                "trial_sd": lab.SIM_TRIAL_SD,
                "review_p": lab.SIM_REVIEW_P, "max_reviews": lab.SIM_MAX_REVIEWS,
                "mouse_p": lab.SIM_MOUSE_P, "rt_median_s": lab.SIM_RT_MEDIAN_S,
                "rt_log_sd": lab.SIM_RT_LOG_SD, "debrief": list(lab.SIM_DEBRIEF)},
    }


def _task_config(sset: StimulusSet, study: dict, seed: int, practice: int, lang: str,
                 pool: list, texts: dict) -> dict | None:
    """config.js ``task`` of a 2ifc or yesno study (None: the rating task): the resolved
    study, clips by level, the question, the instructions (the lab's) and the simulated
    observer's default (experiment/online/tasks.py)."""
    from experiment.procedures import task_of
    if task_of(study)["kind"] == "rating":
        return None
    from experiment.online.tasks import TaskDesign
    design = TaskDesign(sset, study, seed, practice)
    cfg = design.site_config(pool, lang)
    cfg["n_main"] = int(design.procedure("x", []).planned[1])      # the most main trials
    cfg["blank_ms"] = int(design.task.get("blank_ms", 0) or 0)
    cfg["instructions"] = texts[f"instructions_{design.kind}"].format(
        question=cfg["question"], n_practice=practice, n_main=cfg["n_main"])
    return cfg


def _index_html(title: str, lang: str, jatos: bool) -> str:
    tpl = (defaults.WEB_DIR / "index.html").read_text(encoding="utf-8")
    scripts = "\n".join(f'<script src="lib/{name}"></script>'
                        for pkg, name in defaults.JSPSYCH_PACKAGES.items() if pkg != "jspsych")
    return (tpl.replace("{lang}", lang).replace("{title}", title)
            .replace("{plugin_scripts}", scripts)
            .replace("{jatos_script}", '<script src="jatos.js"></script>\n' if jatos else ""))


def _config_js(cfg: dict) -> str:
    return ("// Written by `vrc online build`; the page reads it (docs/online.md).\n"
            "window.VRC_CONFIG = " + json.dumps(cfg, indent=1, ensure_ascii=False) + ";\n")


def _check_out(out: Path) -> None:
    if out.exists() and (not out.is_dir() or (any(out.iterdir()) and not (out / SITE_FILE).is_file())):
        raise SessionError(f"{out}: exists and is not a site made by `vrc online build`; choose a "
                           f"new folder (nothing was changed)")


def _copy_files(out: Path, sset: StimulusSet, libs: dict, nm: Path) -> None:
    """lib/ (jsPsych, without the source-map lines that point at a CDN), app/ and the set's
    files, byte for byte (every clip checked against the manifest's sha256 again)."""
    for sub in ("lib", "app", "stimuli/videos"):
        (out / sub).mkdir(parents=True, exist_ok=True)
    files: dict[str, Path] = {}
    for pkg, (bundle, _v) in libs.items():
        files[f"lib/{defaults.JSPSYCH_PACKAGES[pkg]}"] = bundle
    files["lib/jspsych.css"] = nm / "jspsych" / "css" / "jspsych.css"
    for name in WEB_FILES:
        files[f"app/{name}"] = defaults.WEB_DIR / name
    files["stimuli/manifest.json"] = sset.folder / "manifest.json"
    for c in sset.clips:
        files[f"stimuli/{c.file}"] = c.path
    for rel, src in files.items():
        dst = out / rel
        dst.parent.mkdir(parents=True, exist_ok=True)
        if rel.startswith("lib/") and rel.endswith(".js"):
            # the bundles point their source maps at a CDN: drop that line (nothing remote)
            text = src.read_text(encoding="utf-8")
            dst.write_text(re.sub(r"(?m)^//# sourceMappingURL=.*$", "", text), encoding="utf-8")
        else:
            shutil.copyfile(src, dst)
    for c in sset.clips:                       # what is served is what was verified
        if sha256_file(out / "stimuli" / c.file) != c.sha256:
            raise SessionError(f"{out / 'stimuli' / c.file}: copy differs from the manifest's sha256")


def build_site(stimuli: Path | str, out: Path | str, *, study: Path | str | None = None,
               lang: str = lab.LANG, jatos: bool = False, seed: int = lab.EXPERIMENT_SEED,
               practice: int | None = None, break_every: int | None = None,
               completion_url: str | None = None, node_modules: Path | None = None,
               log=print) -> Path:
    """Build the site (see the module docstring); returns SITE.

    A folder that holds an earlier site is updated in place (its data never lives there:
    `vrc online serve --data` writes elsewhere); any other non-empty folder is refused.
    """
    out = Path(out)
    _check_out(out)
    log(f"checking the stimulus set {stimuli} (sha256 of every clip) ...")
    sset = load_stimulus_set(stimuli)
    libs = _libraries(Path(node_modules or defaults.NODE_MODULES))
    st = _study_dict(Path(study) if study else None, sset)
    practice = int(session_setting(st, "practice")) if practice is None else int(practice)
    break_every = int(session_setting(st, "break_every")) if break_every is None else int(break_every)
    if practice < 0 or break_every < 0:
        raise SessionError("--practice and --break-every must be 0 or more")
    if completion_url is not None and not re.match(r"^https?://", completion_url):
        raise SessionError(f"--completion-url {completion_url!r}: expected an http(s):// address")
    cfg = site_config(sset, lang=lang, study=st, seed=seed, practice=practice,
                      break_every=break_every, mode="server", completion_url=completion_url)

    _copy_files(out, sset, libs, Path(node_modules or defaults.NODE_MODULES))
    title = (st or {}).get("name") or "Virtual RoboCup"
    (out / "index.html").write_text(_index_html(str(title), lang, False), encoding="utf-8")
    (out / "config.js").write_text(_config_js(cfg), encoding="utf-8")
    info = {"format": defaults.SITE_FORMAT, "format_version": defaults.SITE_FORMAT_VERSION,
            "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
            # no absolute paths (a site is copied to a server): the set's copy inside the site
            # and the name of the folder it was built from
            "stimuli": "stimuli", "stimuli_source": Path(stimuli).resolve().name,
            "manifest_sha256": sset.manifest_sha256,
            "clips": len(sset.clips), "lang": lang, "experiment_seed": int(seed),
            "practice": practice, "break_every": break_every, "site_id": cfg["site_id"],
            "libraries": {pkg: v for pkg, (_b, v) in libs.items()}, "study": st,
            "jatos": None}
    if jatos:
        jzip = write_jatos(out, cfg, str(title), lang)
        info["jatos"] = jzip.name                  # beside the site
        log(f"JATOS study archive: {jzip}")
    (out / SITE_FILE).write_text(json.dumps(info, indent=2) + "\n", encoding="utf-8")
    log(f"site: {out} ({len(sset.clips)} clips, {practice} practice trials, lang {lang}, "
        f"jsPsych {libs['jspsych'][1]})")
    return out


def write_jatos(site: Path, cfg: dict, title: str, lang: str) -> Path:
    """A JATOS study archive (.jzip) beside the site: the same files, data sent with
    ``jatos.appendResultData`` (one JSON line per trial; `vrc online import` reads them)."""
    jcfg = dict(cfg, mode="jatos")
    dir_name = re.sub(r"[^A-Za-z0-9_-]", "_", site.name) or "vrc_online"
    jas = {"version": "3", "data": {
        "uuid": str(uuid.uuid5(uuid.NAMESPACE_URL, "vrc-online:" + cfg["site_id"])),
        "title": title, "description": "Virtual RoboCup: judge the skill of simulated soccer teams",
        "groupStudy": False, "linearStudy": False, "allowPreview": False, "dirName": dir_name,
        "comments": "built by `vrc online build --jatos`", "jsonData": None,
        "endRedirectUrl": cfg.get("completion_url"), "studyEntryMsg": None,
        "componentList": [{"uuid": str(uuid.uuid5(uuid.NAMESPACE_URL, "vrc-online-c:" + cfg["site_id"])),
                           "title": "session", "htmlFilePath": "index.html", "reloadable": True,
                           "active": True, "comments": "", "jsonData": None}],
        "batchList": []}}
    path = site.parent / f"{site.name}.jzip"
    tmp = path.with_name(path.name + ".tmp")
    with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr(f"{dir_name}.jas", json.dumps(jas, indent=2))
        for p in sorted(site.rglob("*")):
            rel = p.relative_to(site).as_posix()
            if not p.is_file() or rel in ("config.js", "index.html", SITE_FILE):
                continue
            z.write(p, f"{dir_name}/{rel}",
                    compress_type=zipfile.ZIP_STORED if p.suffix == ".mp4" else zipfile.ZIP_DEFLATED)
        z.writestr(f"{dir_name}/config.js", _config_js(jcfg))
        z.writestr(f"{dir_name}/index.html", _index_html(title, lang, True))
    tmp.replace(path)
    return path
