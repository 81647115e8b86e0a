"""``vrc stimuli verify``: check a stimulus set's files against its manifest."""
from __future__ import annotations

NAME = "verify"
GROUP = "stimuli"
HELP = "check every clip's hash, frame count, frame rate, size and duration"
DESCRIPTION = """\
Reads DIR/manifest.json and checks that every sequence has a clip in every condition, that
every clip (and sound file) exists with the recorded SHA-256, and that each video is H.264
yuv420p with the recorded frame count (cycles x fps / 10: 2 per cycle at 20 frames/s), its
condition's frame rate, size and duration and no audio track; a file in videos/ that the
manifest does not list (other than a rebuild's unfinished ones, listed in .build/pending.json),
a clip entry outside the sequences x conditions, a path leading outside the set or a field of
the wrong type is a problem too. Prints one line per problem; exits 1 if there is any, 0 if the
set is complete. It can run while a rebuild of the set goes on: the old set is checked."""


def add_arguments(parser) -> None:
    parser.add_argument("dir", metavar="DIR", help="the stimulus set's folder")
    parser.add_argument("--no-hash", action="store_true",
                        help="skip the SHA-256 checks (faster; checks the videos only)")


def run(args) -> int:
    import json
    from pathlib import Path

    from stimuli.stimset import verify_stimulus_set

    problems = verify_stimulus_set(args.dir, check_hashes=not args.no_hash)
    for p in problems:
        print(f"problem: {p}")
    if problems:
        print(f"{args.dir}: {len(problems)} problem(s)")
        return 1
    m = json.loads((Path(args.dir) / "manifest.json").read_text())
    print(f"{args.dir}: ok ({len(m['clips'])} clips of {len(m['sequences'])} sequences)")
    return 0
