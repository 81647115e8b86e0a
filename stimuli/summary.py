"""A game's summary as printed by ``vrc logs info`` (and its ``--json`` object)."""
from __future__ import annotations

from collections import Counter
from pathlib import Path

from stimuli.game import Game, slot_name


def game_summary(game: Game) -> dict:
    """Plain-JSON summary: version, teams, score, cycles, frames, players, goals, kicks, modes."""
    goals = [{"cycle": int(g["time"]), "side": str(g["side"]),
              "scorer": slot_name(int(g["scorer"])) if g["scorer"] >= 0 else None}
             for g in game.goals]
    modes = Counter(name for _, name in game.playmode_changes)
    return {
        "file": Path(game.path).name,
        "path": game.path,
        "version": game.version,
        "teams": list(game.team_names),
        "score": list(game.final_score),
        "last_cycle": game.last_cycle,
        "first_cycle": int(game.time[0]) if game.n_frames else 0,
        "frames": game.n_frames,
        "cycles": int(len(game.cycle_frames())),
        "complete": any(name == "time_over" for _, name in game.playmode_changes),
        "result": game.result,
        "half_time_cycle": int(game.time[game.half_time_frame]) if game.half_time_frame >= 0 else None,
        "active_players": game.active_per_side(),
        "goals": goals,
        "kicks": game.kick_counts(),
        "tackles": {"l": int((game.tackles["side"] == "l").sum()),
                    "r": int((game.tackles["side"] == "r").sum())},
        "kickoffs": [{"cycle": int(k["time"]), "side": str(k["side"])} for k in game.kickoffs],
        "playmodes": dict(sorted(modes.items(), key=lambda kv: (-kv[1], kv[0]))),
        "skipped_lines": game.skipped_lines,
    }


def format_summary(s: dict) -> str:
    left, right = (t if t is not None else "(no team)" for t in s["teams"])
    lines = [f"{s['file']}  [{s['version']}]",
             f"  {left} {s['score'][0]} - {s['score'][1]} {right}"
             + ("" if s["complete"] else "   (no time_over: the game was cut short)"),
             (f"  cycles {s['first_cycle']}..{s['last_cycle']} ({s['cycles']} distinct), "
              f"{s['frames']} show frames"
              + (f", second half from cycle {s['half_time_cycle']}" if s["half_time_cycle"] else ""))
             if s["frames"] else "  no show records (a header-only log)",
             f"  active players: left {s['active_players']['l']}, right {s['active_players']['r']}",
             f"  kicks: left {s['kicks']['l']}, right {s['kicks']['r']};  tackles: left "
             f"{s['tackles']['l']}, right {s['tackles']['r']}"]
    if s["goals"]:
        g = ", ".join(f"{x['cycle']}{x['side']}" for x in s["goals"])
        lines.append(f"  goals ({len(s['goals'])}): {g}")
    else:
        lines.append("  goals: none")
    if s["playmodes"]:
        lines.append("  play modes: " + ", ".join(f"{k} {v}" for k, v in s["playmodes"].items()))
    if s["skipped_lines"]:
        lines.append(f"  skipped {s['skipped_lines']} damaged line(s) (--lenient)")
    return "\n".join(lines)
