"""tests/forkserver.py: a forked ``vrc`` command behaves as ``python -m vrc`` does (its exit
status, output, directory, environment and signals), and what it cannot serve runs as a plain
subprocess."""
from __future__ import annotations

import os
import signal
import subprocess
import sys

import forkserver


def _analyze(*args):
    return [sys.executable, "-m", "vrc", "analyze", *map(str, args)]


def test_a_forked_command_gives_what_a_subprocess_gives(tmp_path, teams):
    (tmp_path / "work").mkdir()
    cmd = _analyze("missing", "--teams", teams, "--out", tmp_path / "out")
    env = dict(os.environ, VRC_SOMETHING="1")       # VRC_* settings may differ from the server's
    kw = dict(cwd=tmp_path / "work", capture_output=True, text=True, timeout=120, env=env)
    plain = subprocess.run(cmd, **kw)
    forked = forkserver.run(cmd, **kw)
    assert forkserver.kind_of(cmd) == "analysis"
    assert (forked.returncode, forked.stdout, forked.stderr) == (
        plain.returncode, plain.stdout, plain.stderr) == (2, "",
                                                          "vrc: error: missing: data directory not found\n")
    usage = forkserver.run(_analyze("--help"), capture_output=True, text=True, timeout=120)
    assert usage.returncode == 0 and usage.stdout.startswith("usage: vrc analyze")


def test_a_forked_command_is_a_process_of_its_own(tmp_path):
    cpu = forkserver.CHILD_CPU[0]
    proc = forkserver.popen(_analyze(tmp_path, "--teams", tmp_path / "t.csv", "--out",
                                     tmp_path / "out"), stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)
    assert isinstance(proc, forkserver.ForkedProcess) and proc.pid not in (os.getpid(), 0)
    os.kill(proc.pid, signal.SIGSTOP)                   # held before it can finish
    assert proc.poll() is None
    os.kill(proc.pid, signal.SIGKILL)
    assert proc.wait(timeout=60) == -signal.SIGKILL and proc.stderr.read() == b""
    proc.stderr.close()
    assert forkserver.CHILD_CPU[0] >= cpu                # its CPU is counted for VRC_TEST_CPU


def test_another_environment_gets_a_server_of_its_own_and_other_commands_run_plain(tmp_path):
    seed = str(int(os.environ.get("PYTHONHASHSEED") or 0) + 1)
    other_env = dict(os.environ, PYTHONHASHSEED=seed)  # read at the interpreter's start
    code = "import sys; print(sys.flags.hash_randomization, hash('vrc'))"
    want = subprocess.run([sys.executable, "-c", code], env=other_env, capture_output=True,
                          text=True).stdout
    script = tmp_path / "vrc"                   # `python -m vrc` from this folder: its hash
    script.mkdir()
    (script / "__main__.py").write_text(code + "\n")
    servers = len(forkserver._SERVERS)
    out = forkserver.run([sys.executable, "-m", "vrc", "analyze"], cwd=tmp_path, env=other_env,
                         capture_output=True, text=True, timeout=120)
    assert len(forkserver._SERVERS) == servers + 1
    assert out.returncode == 0 and out.stdout == want, out.stderr[-2000:]
    build = [sys.executable, "-m", "vrc", "stimuli", "build", "--help"]
    assert forkserver.kind_of(build) is None
    plain = forkserver.popen(build, stdout=subprocess.DEVNULL)
    assert isinstance(plain, subprocess.Popen) and plain.wait(timeout=120) == 0
