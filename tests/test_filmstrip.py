"""`vrc stimuli filmstrip`: consecutive frames of one player with his feet's state."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from stimuli.render import filmstrip as fs

ROOT = Path(__file__).resolve().parents[1]
LOG = ROOT / "data" / "logs" / "g02_Passer_0-vs-HELIOS_base_49.rcg.gz"


def test_foot_states_name_every_frame_and_the_sliding():
    from stimuli.animation import animate
    from stimuli.rcg import read_game

    m = animate(read_game(LOG), 2000, 20, "both")
    lines = fs.foot_states(m, 3)
    assert len(lines) == m.n_frames
    assert all(line.startswith("L ") and " R " in line for line in lines)
    assert any("down" in line for line in lines) and any("air" in line for line in lines)
    # a planted foot after a planted frame reports how far it slid
    assert any("cm" in line for line in lines)
    assert fs._slid("L down 4.2cm  R air") and not fs._slid("L down 0.0cm  R down 2.9cm")
    m.present = m.present.copy()
    m.present[5:, 3] = False
    assert fs.foot_states(m, 3)[6] == "L absent  R absent"


@pytest.mark.gl
def test_filmstrip_command_tiles_the_frames(tmp_path):
    from PIL import Image
    out = tmp_path / "strip.png"
    res = subprocess.run([sys.executable, "-m", "vrc", "stimuli", "filmstrip", str(LOG),
                          "--start", "2000.5", "--player", "r4", "--frames", "6",
                          "--columns", "3", "--out", str(out)],
                         capture_output=True, text=True, cwd=ROOT)
    assert res.returncode == 0, res.stderr
    img = np.asarray(Image.open(out))
    w, h = fs.TILE
    assert img.shape[1] == 3 * w and img.shape[0] > 2 * h
    tiles = [img[28 + r * (h + 34):28 + r * (h + 34) + h, c * w:(c + 1) * w]
             for r in range(2) for c in range(3)]
    assert all(t.std() > 5 for t in tiles)
    assert any(np.abs(tiles[0].astype(int) - t).sum() > 0 for t in tiles[1:])   # he moves
    res = subprocess.run([sys.executable, "-m", "vrc", "stimuli", "filmstrip", str(LOG),
                          "--start", "2000", "--player", "l12", "--out", str(out)],
                         capture_output=True, text=True, cwd=ROOT)
    assert res.returncode == 2 and "no player 'l12'" in res.stderr
    assert "Traceback" not in res.stderr
