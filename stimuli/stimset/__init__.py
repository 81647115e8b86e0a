"""The stimulus-set package: a study -> a folder of clips, a manifest and a contact sheet.

Modules: :mod:`~stimuli.stimset.study` (the study and its checks), :mod:`~.clip` (one clip's
job and worker), :mod:`~.executors` (where jobs run), :mod:`~.manifest` (manifest.json),
:mod:`~.sheet` (contact sheet), :mod:`~.verify` (checking a set), :mod:`~.resample` (clips
at any fps from the 20 Hz motion), :mod:`~.software` (versions and code fingerprint),
:mod:`~.build` (the whole build). Importing this package opens no OpenGL context and needs no PsychoPy.
"""
from __future__ import annotations

# The names below are imported on first use (PEP 562), not with the package: a build's render
# worker unpickles stimuli.stimset.clip.render_clips, which imports this package first, and the
# build's own imports (attack selection, pandas) cost every worker 0.45 CPU s it never used.
_WHERE = {"build": ("build_stimulus_set", "resolve_study"),
          "clip": ("ClipJob", "goal_width_of"),
          "executors": ("default_jobs",),
          "manifest": ("FORMAT", "FORMAT_VERSION", "MANIFEST", "read_manifest"),
          "software": ("code_fingerprint", "software_versions"),
          "study": ("CONDITIONS", "STUDY_FILE", "X264_PRESETS", "Condition", "Study",
                    "check_study", "load_study", "loads_study", "paper_study",
                    "parse_resolution", "study_of_manifest", "study_toml"),
          "verify": ("verify_stimulus_set",)}
_MODULE_OF = {name: mod for mod, names in _WHERE.items() for name in names}


def __getattr__(name: str):
    if name not in _MODULE_OF:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    import importlib
    value = getattr(importlib.import_module(f"{__name__}.{_MODULE_OF[name]}"), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_MODULE_OF))


__all__ = list(_MODULE_OF)
