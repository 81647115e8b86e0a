"""The contact sheet: one thumbnail per clip (rows: sequences, columns: conditions)."""
from __future__ import annotations

import os
from pathlib import Path

from stimuli.errors import StimuliError
from stimuli.render import defaults as D
from stimuli.stimset.manifest import STATE_DIR


def contact_sheet(out: Path, clips: list[dict]) -> str:
    """One thumbnail per clip (rows: sequences, columns: conditions, and a [procedure] set's
    levels of each) -> contact_sheet.png."""
    from PIL import Image, ImageDraw, ImageFont

    from stimuli.video import frame_at
    seqs = list(dict.fromkeys(c["sequence_id"] for c in clips))
    names = list(dict.fromkeys(c["condition"] for c in clips))
    conds = sorted(dict.fromkeys((c["condition"], c.get("level")) for c in clips),
                   key=lambda k: (names.index(k[0]), k[1] if k[1] is not None else 0))
    tw = D.THUMB_WIDTH
    th = max(1, round(tw * clips[0]["height"] / clips[0]["width"])) if clips else 180
    pad, label = 6, 18
    sheet = Image.new("RGB", (pad + len(conds) * (tw + pad), pad + len(seqs) * (th + label + pad)),
                      (32, 32, 32))
    draw = ImageDraw.Draw(sheet)
    try:
        font = ImageFont.truetype("DejaVuSans.ttf", 13)
    except OSError:
        font = ImageFont.load_default()
    for c in clips:
        name = Path(c["file"]).stem
        tp = out / STATE_DIR / "thumbs" / f"{name}.png"
        try:
            img = Image.open(tp).convert("RGB")
        except OSError:
            img = Image.fromarray(frame_at(out / c["file"], c["frames"] // 2))
        img = img.resize((tw, th))
        i, j = seqs.index(c["sequence_id"]), conds.index((c["condition"], c.get("level")))
        x, y = pad + j * (tw + pad), pad + i * (th + label + pad)
        lv = "" if c.get("level") is None else f" {c['level']:g}"
        draw.text((x + 2, y + 1), f"{c['sequence_id']}  {c['condition']}{lv}",
                  fill=(235, 235, 235), font=font)
        sheet.paste(img, (x, y + label))
    path = out / "contact_sheet.png"
    tmp = path.with_name("contact_sheet.tmp.png")
    try:
        sheet.save(tmp)
        os.replace(tmp, path)
    except OSError as exc:
        raise StimuliError(f"{path}: cannot write ({exc.strerror or exc})") from exc
    return "contact_sheet.png"
