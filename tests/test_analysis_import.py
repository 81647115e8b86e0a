"""analysis/ imports (and runs) without PsychoPy, OpenGL, stimuli or experiment."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

BLOCKED = ["psychopy", "moderngl", "glcontext", "pyglet", "OpenGL", "stimuli", "experiment"]

SCRIPT = f"""
import sys, importlib, pkgutil
for name in {BLOCKED!r}:
    sys.modules[name] = None          # any import of these now raises ImportError
import analysis
mods = sorted(m.name for m in pkgutil.iter_modules(analysis.__path__))
for m in mods:
    importlib.import_module("analysis." + m)
import vrc.commands.analyze, vrc.commands.simulate, vrc.commands.power
# and a real computation, which imports pingouin, statsmodels and matplotlib on the way
import numpy as np, pandas as pd
from analysis.stats import rm_anova
from analysis.figures import power_figure
from analysis.power import power_curve
rng = np.random.default_rng(0)
d = pd.DataFrame([(f"p{{i}}", c, rng.normal()) for i in range(6) for c in ("none", "run", "kick", "both")],
                 columns=["participant", "condition", "mean_grade"])
rm_anova(d)
power_figure(power_curve([4, 6], sims=20), 0.8, __import__("pathlib").Path(sys.argv[1]))
loaded = [n for n in {BLOCKED!r} if sys.modules.get(n) is not None]
assert not loaded, loaded
print("OK", len(mods))
"""


def test_analysis_imports_without_psychopy_or_opengl(tmp_path):
    r = subprocess.run([sys.executable, "-c", SCRIPT, str(tmp_path)], cwd=ROOT, capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("OK")
    assert int(r.stdout.split()[1]) >= 8      # every module of analysis/ was imported
    assert (tmp_path / "power.png").exists()
