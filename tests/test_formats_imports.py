"""The import graph: formats at the bottom; stimuli, experiment and analysis never import each
other; formats loads no pandas, PsychoPy or OpenGL (docs/architecture.md)."""
from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PARTS = ("formats", "stimuli", "experiment", "analysis", "vrc")


def _imports(package: str) -> dict[str, set[str]]:
    """{module file: the top-level packages it imports}, from the source (every import,
    also those inside functions)."""
    out = {}
    for path in sorted((ROOT / package).rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
        names = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names |= {a.name.split(".")[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module.split(".")[0])
        out[str(path.relative_to(ROOT))] = names
    return out


def test_formats_imports_none_of_the_parts():
    bad = {f: sorted(n & set(PARTS) - {"formats"}) for f, n in _imports("formats").items()}
    assert not {f: n for f, n in bad.items() if n}


def test_formats_imports_only_light_libraries():
    allowed = set(sys.stdlib_module_names) | {"formats", "numpy", "jsonschema", "tomlkit",
                                               "orjson"}
    heavy = {f: sorted(n - allowed) for f, n in _imports("formats").items()}
    assert not {f: n for f, n in heavy.items() if n}


def test_the_parts_do_not_import_each_other():
    found = {}
    for part in ("stimuli", "experiment", "analysis"):
        others = {"stimuli", "experiment", "analysis", "vrc"} - {part}
        for f, names in _imports(part).items():
            if names & others:
                found[f] = sorted(names & others)
    assert not found


def test_the_parts_import_formats():
    for part in ("stimuli", "experiment", "analysis"):
        assert any("formats" in n for n in _imports(part).values()), part


def test_importing_formats_loads_no_pandas_psychopy_or_opengl():
    code = ("import sys, formats.study, formats.manifest, formats.trials, formats.frames, "
            "formats.session, formats.results, formats.tasks, formats.conditions; "
            "formats.study.loads_study(formats.study.study_toml(formats.study.paper_study())); "
            "print(sorted(m for m in ('pandas', 'psychopy', 'moderngl', 'scipy', 'stimuli', "
            "'experiment', 'analysis') if m in sys.modules))")
    res = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "[]"
