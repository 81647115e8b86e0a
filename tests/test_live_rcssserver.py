"""The live viewer against a real rcssserver (optional): a short real-time game of two small
Python teams, watched from before the players connect until the server has quit.

Runs where an ``rcssserver`` binary is on PATH (rcssserver 19; see
../shared/rcss/README.md for building one outside the project) and ``unshare -n`` works (the
server listens on 0.0.0.0 and cannot be told otherwise, so it runs in a loopback-only network
namespace); skipped with the reason otherwise.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = [pytest.mark.xvfb, pytest.mark.gl]
ROOT = Path(__file__).resolve().parents[1]
TEAMS = Path(os.environ.get("VRC_SHARED", ROOT.parent / "shared")) / "rcss" / "run_team.py"


def _why_not() -> str | None:
    if shutil.which("rcssserver") is None:
        return "no rcssserver binary on PATH (build one: ../shared/rcss/README.md)"
    if shutil.which("unshare") is None or shutil.which("ip") is None:
        return "needs unshare and ip for a loopback-only network namespace"
    try:
        ok = subprocess.run(["unshare", "-n", "true"], capture_output=True, timeout=20)
    except (OSError, subprocess.TimeoutExpired):
        return "unshare -n does not work here"
    if ok.returncode != 0:
        return "unshare -n is not permitted here (needs root or user namespaces)"
    if not TEAMS.is_file():
        return f"the team clients are missing: {TEAMS}"
    return None


WHY = _why_not()


@pytest.mark.skipif(WHY is not None, reason=WHY or "")
def test_a_real_game_from_start_to_end(xdisplay, tmp_path):
    from stimuli.rcg import read_game

    # 2 x 5 s halves (100 cycles), kick-off 5 s after the start, quit 2 s after the end
    script = f"""
set -e
ip link set lo up
cd {tmp_path}
export RCSS_CONF_DIR={tmp_path}/conf DISPLAY={xdisplay}
rcssserver server::synch_mode=false server::auto_mode=true server::fullstate_l=true \\
    server::fullstate_r=true player::allow_mult_default_type=true server::nr_extra_halfs=0 \\
    server::penalty_shoot_outs=false server::game_log_version=6 server::half_time=5 \\
    server::connect_wait=50 server::kick_off_wait=20 server::game_over_wait=20 \\
    server::text_logging=false \\
    > server.out 2>&1 &
S=$!
sleep 1
{sys.executable} -m vrc view --server 127.0.0.1:6000 --seconds 60 --no-sound \\
    --size 320x180 > view.json 2> view.err &
V=$!
sleep 2
{sys.executable} {TEAMS} -n 5 chaser Chaser > left.out 2>&1 &
{sys.executable} {TEAMS} -n 5 passer Passer > right.out 2>&1 &
rc=0
wait $V || rc=$?
echo "viewer exit $rc" >> view.err
wait $S || true
"""
    out = subprocess.run(["unshare", "-n", "bash", "-c", script], capture_output=True, text=True,
                         timeout=240, env={**os.environ, "PYTHONPATH": str(ROOT)})
    err = (tmp_path / "view.err").read_text()
    assert "viewer exit 0" in err, (out.stdout, out.stderr, err)
    assert "Traceback" not in err
    stats = json.loads((tmp_path / "view.json").read_text().strip().splitlines()[-1])
    for state in ("connecting", "waiting for players", "live", "game over"):
        assert state in stats["states"], stats["states"]
    assert err.count("vrc view: live\n") == 1            # printed once per change
    logs = sorted(tmp_path.glob("*.rcg*"))
    assert logs, "the server wrote no game log"
    game = read_game(logs[-1])
    left, right = game.team_names
    sl, sr = (int(v) for v in game.score[-1])
    assert stats["state"].startswith(f"game over: {left} {sl} : {sr} {right}"), stats["state"]
    assert "server silent" in stats["state"]             # it quit after the end
    assert stats["goal_width"] == pytest.approx(float(game.server_param["goal_width"]))
