"""Checks that this machine can run every part of the platform, and says how to fix what is missing."""
from __future__ import annotations

import importlib
import os
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


@dataclass
class Check:
    name: str
    ok: bool
    detail: str
    fix: str = ""


def _python() -> Check:
    v = sys.version_info
    ok = (v.major, v.minor) == (3, 11)
    return Check("Python 3.11", ok, sys.version.split()[0],
                 "" if ok else "use Python 3.11 (psychopy 2026.2.5 is pinned for it): make clean && make test")


def _packages() -> list[Check]:
    out = []
    for mod, pip in (("numpy", "numpy"), ("pandas", "pandas"), ("scipy", "scipy"),
                     ("statsmodels", "statsmodels"), ("pingouin", "pingouin"),
                     ("matplotlib", "matplotlib"), ("moderngl", "moderngl"),
                     ("imageio_ffmpeg", "imageio-ffmpeg"), ("av", "av")):
        try:
            m = importlib.import_module(mod)
            out.append(Check(f"package {pip}", True, getattr(m, "__version__", "installed")))
        except Exception as exc:  # noqa: BLE001 - any import failure is a finding
            out.append(Check(f"package {pip}", False, f"{type(exc).__name__}: {exc}",
                             f"{sys.executable} -m pip install -e '.[session,test]'"))
    return out


def _run_py(code: str, env=None, timeout=60) -> tuple[bool, str]:
    try:
        r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           timeout=timeout, env={**os.environ, **(env or {})})
    except subprocess.TimeoutExpired:
        return False, f"timed out after {timeout} s"
    text = (r.stdout.strip() or r.stderr.strip().splitlines()[-1] if r.stderr.strip() else r.stdout.strip())
    return r.returncode == 0, text


def _psychopy() -> Check:
    ok, text = _run_py("import pyglet; pyglet.options['shadow_window'] = False\n"
                       "import psychopy; print(psychopy.__version__)")
    want = "2026.2.5"
    good = ok and text.strip() == want
    return Check("PsychoPy import", good, text if ok else f"import failed: {text}",
                 "" if good else f"{sys.executable} -m pip install psychopy=={want}")


def _egl() -> Check:
    ok, text = _run_py("import moderngl\nctx = moderngl.create_standalone_context(backend='egl')\n"
                       "print(ctx.info['GL_RENDERER'], ctx.info['GL_VERSION'])")
    return Check("OpenGL offscreen (EGL)", ok, text,
                 "" if ok else "apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri (Mesa's EGL)")


def _display() -> Check:
    if os.environ.get("DISPLAY"):
        return Check("display", True, f"DISPLAY={os.environ['DISPLAY']}")
    xvfb = shutil.which("Xvfb")
    if xvfb:
        return Check("display", True, f"no DISPLAY; Xvfb at {xvfb} (sessions and tests start it)")
    return Check("display", False, "no DISPLAY and no Xvfb",
                 "apt-get install xvfb xauth (or run on a machine with a screen)")


def _ffmpeg() -> Check:
    try:
        import imageio_ffmpeg
        exe = imageio_ffmpeg.get_ffmpeg_exe()
        v = subprocess.run([exe, "-version"], capture_output=True, text=True, timeout=20).stdout.split("\n")[0]
        ok = "libx264" in subprocess.run([exe, "-hide_banner", "-encoders"], capture_output=True,
                                         text=True, timeout=20).stdout
        return Check("ffmpeg with libx264", ok, f"{exe}: {v}", "" if ok else "pip install -U imageio-ffmpeg")
    except Exception as exc:  # noqa: BLE001
        return Check("ffmpeg with libx264", False, str(exc), "pip install imageio-ffmpeg")


def _writable(path: Path, what: str) -> Check:
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path):
            pass
        return Check(f"write access: {what}", True, str(path))
    except OSError as exc:
        return Check(f"write access: {what}", False, f"{path}: {exc.strerror}",
                     f"make {path} writable or choose another folder (--data / --out)")


def _debian() -> Check:
    from shutil import which
    if not which("dpkg-query"):
        return Check("Debian packages", True, "not a Debian system: skipped")
    wanted = ["xvfb", "xauth", "libegl1", "libegl-mesa0", "libgl1-mesa-dri", "libjack-jackd2-0"]
    missing = [p for p in wanted if "install ok installed" not in subprocess.run(
        ["dpkg-query", "-W", "-f=${Status}", p], capture_output=True, text=True).stdout]
    return Check("Debian packages", not missing, "all present" if not missing else "missing: " + " ".join(missing),
                 "" if not missing else "sudo apt-get install " + " ".join(missing))


def _presentation() -> Check:
    # Frame timing can only be judged on the lab computer's own display, by playing clips.
    return Check("clip presentation", True,
                 "not checked here: on the lab computer run `vrc session check-display --stimuli "
                 "DIR --fullscreen` (refresh rate, late frames, verdict)")


def run_checks(data_dir: Path | None = None) -> list[Check]:
    checks = [_python(), *_packages(), _psychopy(), _egl(), _display(), _ffmpeg(), _debian()]
    checks.append(_writable(data_dir or ROOT / "data" / "sessions", "session data"))
    checks.append(_presentation())
    from stimuli.rcg.cache import cache_dir
    checks.append(_writable(cache_dir(), "log cache"))
    return checks
