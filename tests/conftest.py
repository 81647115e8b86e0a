"""Shared fixtures: where the real logs are, a real X display (Xvfb) for window tests, and one
folder per test run where the stimulus sets that many tests use are built once.

Safe under pytest-xdist (``make test`` runs two workers per core): every worker is its own
process with its own Xvfb, whose display number Xvfb itself chooses. The sessions and analyses
that tests start as ``vrc`` processes are forked from per-worker servers (tests/forkserver.py).
"""
from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DATA_LOGS = ROOT / "data" / "logs"
# ../shared beside the clone (CI lays it there); read-only.
SHARED = Path(os.environ.get("VRC_SHARED", ROOT.parent / "shared"))
SHARED_LOGS = SHARED / "logs"


# Modules with tests of a minute or more (sessions in real windows, browsers, psychometric fits,
# builds, mutation sweeps), with the wall time of their tests summed (seconds; `make test` on 2
# cores with 4 workers, 2026-12-24: VRC_TEST_CPU's start and end columns).
SLOW_MODULES = {"test_session_tasks.py": 221, "test_session.py": 210, "test_analysis_tasks.py": 110,
                "test_online_browser.py": 103, "test_online_tasks.py": 99,
                "test_safety_build.py": 96, "test_safety_session.py": 91, "test_player.py": 75,
                "test_build.py": 74, "test_study.py": 68, "test_safety_analysis.py": 66,
                "test_analysis_psychometric.py": 60, "test_online_server.py": 59,
                "test_demo.py": 54, "test_rcg_mutation.py": 44, "test_viewer.py": 44,
                "test_render.py": 43, "test_rcg.py": 39}


def pytest_collection_modifyitems(config, items):
    """Under xdist, every worker starts on slow modules: worksteal hands worker k the k-th
    contiguous share of the collection (and steals from the end of a share), so the slow
    modules are dealt out (whole, the heaviest first, to the lightest share) to the starts of
    the shares, and the run ends on short tests instead of one worker finishing a long
    session alone. Every worker sorts the same way (xdist checks that the orders agree)."""
    workers = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1") or 1)
    if not os.environ.get("PYTEST_XDIST_WORKER") or workers < 2:
        return
    modules: dict[str, list] = {}
    for item in items:
        modules.setdefault(item.path.name, []).append(item)
    shares: list[list] = [[] for _ in range(workers)]
    load = [0.0] * workers
    for name in sorted(SLOW_MODULES, key=lambda m: -SLOW_MODULES[m]):
        if name in modules:
            k = load.index(min(load))
            shares[k] += modules.pop(name)
            load[k] += SLOW_MODULES[name]
    rest = [item for group in modules.values() for item in group]
    ends, left = [], len(items)                     # the shares worksteal sends at the start
    for k in range(workers):
        left -= left // (workers - k)
        ends.append(len(items) - left)
    order: list = []
    for end, share in zip(ends, shares):
        room = max(0, end - len(order) - len(share))
        order += share + rest[:room]
        rest = rest[room:]
    items[:] = order + rest


def shared_run_folder(tmp_path_factory) -> Path:
    """A folder that every process of this test run sees and no other run does.

    Under xdist each worker's base temp is ``<run>/popen-gwN``, so the run's folder is its
    parent; without xdist it is the base temp itself (its parent holds the other runs).
    """
    base = tmp_path_factory.getbasetemp()
    folder = (base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base) / "shared"
    folder.mkdir(exist_ok=True)
    return folder


@pytest.fixture(scope="session", autouse=True)
def _stimulus_set_cache(tmp_path_factory):
    """Real stimulus sets (tests/stimset_fixture.py) are built once per run, not per worker."""
    import stimset_fixture

    stimset_fixture.use_shared_cache(shared_run_folder(tmp_path_factory) / "stimsets")


#: The four teams of the paper's Table 1 as a teams.csv (rank and goals).
TEAMS = "team,rank,goals_for,goals_against\nSopra1,1,34,0\nSopra3,2,14,10\nSopra4,3,3,10\nKrislet,4,0,31\n"


@pytest.fixture()
def teams(tmp_path) -> Path:
    """A teams.csv of the four teams (:data:`TEAMS`) in the test's folder."""
    p = tmp_path / "teams.csv"
    p.write_text(TEAMS)
    return p


@pytest.fixture(scope="session")
def shared_logs() -> Path:
    if not SHARED_LOGS.is_dir():
        pytest.fail(f"the shared logs are missing: expected {SHARED_LOGS} (set VRC_SHARED)")
    return SHARED_LOGS


@pytest.fixture(scope="session")
def data_logs() -> Path:
    return DATA_LOGS


@pytest.fixture(scope="session")
def xdisplay():
    """A real X display: the current one, or an Xvfb started for the test session."""
    from stimuli.xdisplay import x_display

    with x_display(1280, 720) as disp:
        yield disp


_EGL_SEEN: list[str] = []


@pytest.hookimpl(trylast=True)
def pytest_runtest_teardown(item):
    """No offscreen (EGL) context in pytest's process: it once broke the PsychoPy (GLX) windows
    of later tests, and under xdist which tests share a worker changes from run to run. Render
    in a child process (spawned pool, subprocess) instead."""
    gl = sys.modules.get("stimuli.render.gl")
    if gl is not None and getattr(gl, "_CTX", None) is not None and not _EGL_SEEN:
        _EGL_SEEN.append(item.nodeid)       # reported once, at the test that made it
        pytest.fail(f"{item.nodeid} made an EGL context in the test process (render in a child "
                    "process)", pytrace=False)


@pytest.fixture()
def server(site, tmp_path):
    """The online server (experiment.online) on a free port, serving the module's ``site``
    fixture into this test's folder, in a thread; shut down after the test."""
    import threading

    from experiment.online.server import make_server

    srv = make_server(site, tmp_path / "data", port=0, log=lambda m: None)
    th = threading.Thread(target=srv.serve_forever, daemon=True)
    th.start()
    yield srv
    srv.shutdown()
    srv.server_close()


@pytest.fixture()
def tmpfs():
    """``tmpfs(path, size)`` mounts a small tmpfs there (a disk that fills up; root only, the
    test is skipped elsewhere); whatever is still mounted is unmounted after the test."""
    import shutil
    import subprocess

    mounted: list[Path] = []

    def mount(path: Path, size: str) -> Path:
        if os.geteuid() != 0 or shutil.which("mount") is None:
            pytest.skip("a small tmpfs needs root (the injected-ENOSPC tests cover the writers)")
        path.mkdir(parents=True, exist_ok=True)
        res = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)],
                             capture_output=True, text=True)
        if res.returncode:
            pytest.skip(f"cannot mount a tmpfs here: {res.stderr.strip()}")
        mounted.append(path)
        return path

    yield mount
    for path in reversed(mounted):
        if os.path.ismount(path):
            subprocess.run(["umount", "-l", str(path)], capture_output=True)


# -- CPU time per test (VRC_TEST_CPU=FILE): wall times say little on a loaded machine --------
def _cpu_s() -> tuple[float, float]:
    """(this process, the children it waited for) in CPU seconds."""
    import resource

    import forkserver                   # the commands its servers forked are children too
    s, c = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return s.ru_utime + s.ru_stime, c.ru_utime + c.ru_stime + forkserver.CHILD_CPU[0]


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    """With VRC_TEST_CPU=FILE, each test's CPU seconds (set-up, call and teardown; this process
    and the children it waited for: builds, sessions) are appended to FILE, with the
    children's share in a third column, then the xdist worker and the test's start and end
    (Unix time: which tests ran side by side, and when the cores idled)."""
    out = os.environ.get("VRC_TEST_CPU")
    t0, w0 = (_cpu_s(), time.time()) if out else ((0.0, 0.0), 0.0)
    yield
    if out:
        own, children = (b - a for a, b in zip(t0, _cpu_s()))
        worker = os.environ.get("PYTEST_XDIST_WORKER", "-")
        with open(out, "a") as fh:           # one short line: an atomic append
            fh.write(f"{own + children:.2f}\t{item.nodeid}\t{children:.2f}\t{worker}\t"
                     f"{w0:.2f}\t{time.time():.2f}\n")


def pytest_terminal_summary(terminalreporter):
    out = os.environ.get("VRC_TEST_CPU")
    if out and not os.environ.get("PYTEST_XDIST_WORKER") and os.path.exists(out):
        rows = sorted((line.split("\t")[:2] for line in open(out).read().splitlines()),
                      key=lambda r: -float(r[0]))
        terminalreporter.write_sep("=", f"CPU seconds per test (of {sum(float(r[0]) for r in rows):.0f})")
        for cpu, nodeid in rows[:25]:
            terminalreporter.write_line(f"{float(cpu):8.2f}s cpu  {nodeid}")
