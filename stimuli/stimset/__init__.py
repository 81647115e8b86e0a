"""The stimulus-set package: a study -> a folder of clips, a manifest and a contact sheet.

Modules: :mod:`~stimuli.stimset.study` (the study and its checks), :mod:`~.clip` (one clip's
job and worker), :mod:`~.executors` (where jobs run), :mod:`~.manifest` (manifest.json),
:mod:`~.sheet` (contact sheet), :mod:`~.verify` (checking a set), :mod:`~.resample` (clips
at any fps from the 20 Hz motion), :mod:`~.software` (versions and code fingerprint),
:mod:`~.build` (the whole build). Importing this package opens no OpenGL context and needs no PsychoPy.
"""
from __future__ import annotations

from stimuli.stimset.build import build_stimulus_set, resolve_study
from stimuli.stimset.clip import ClipJob, goal_width_of
from stimuli.stimset.executors import default_jobs
from stimuli.stimset.manifest import FORMAT, FORMAT_VERSION, MANIFEST, read_manifest
from stimuli.stimset.software import code_fingerprint, software_versions
from stimuli.stimset.study import (CONDITIONS, STUDY_FILE, X264_PRESETS, Condition, Study,
                                   check_study, load_study, loads_study, paper_study,
                                   parse_resolution, study_of_manifest, study_toml)
from stimuli.stimset.verify import verify_stimulus_set

__all__ = ["build_stimulus_set", "verify_stimulus_set", "ClipJob", "goal_width_of",
           "default_jobs", "FORMAT", "FORMAT_VERSION", "MANIFEST", "read_manifest",
           "code_fingerprint", "software_versions", "CONDITIONS", "X264_PRESETS",
           "parse_resolution", "resolve_study", "Condition", "Study", "STUDY_FILE", "check_study",
           "load_study", "loads_study", "paper_study", "study_of_manifest", "study_toml"]
