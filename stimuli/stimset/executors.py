"""Where clip jobs run: in this process, a local process pool (spawn), or a Dask cluster.

Every runner takes ``todo`` (a list of ``(ClipJob, key)``) and calls ``finished(job, key, rec)``
in this process for each clip as it completes, and ``bar.update(1)`` where a bar is given.
Locally the clips of one sequence still to be made go to one worker together
(:func:`sequence_units`), which renders the layer their frames share once.
"""
from __future__ import annotations

import os
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

from stimuli.errors import StimuliError
from stimuli.stimset.clip import clip_motion, render_clip_remote, render_clips


def default_jobs() -> int:
    """Clips made at once by default: one per core up to 4 cores, then one per 2 cores.

    A single clip leaves the cores idle while its renderer waits for the encoder and the other
    way round; two clips at a time fill them. On the idle 2-core reference machine
    ``vrc bench render --jobs 1,2`` measured 34.2 frames/s end to end with one clip at a
    time and 42.5 with two (with other heavy load present the order can reverse: pass
    ``--jobs 1`` on a busy machine).
    """
    n = os.cpu_count() or 1
    return n if n <= 4 else n // 2


def sequence_units(todo) -> list[list]:
    """``todo`` gathered by sequence (log and first cycle), in the order of first appearance:
    one unit of work per sequence, its ``(job, key)`` pairs in their order."""
    units: dict = {}
    for job, key in todo:
        units.setdefault((job.log_path, job.sequence_id, job.start_cycle), []).append((job, key))
    return list(units.values())


def unit_name(unit) -> str:
    """The clips of a unit, for messages: ``s01_none (with s01_run, s01_kick)``."""
    names = [job.name for job, _ in unit]
    return names[0] + (f" (with {', '.join(names[1:])})" if len(names) > 1 else "")


def run_serial(todo, out: Path, finished, bar=None) -> None:
    """Render the clips in this process, a sequence at a time."""
    for unit in sequence_units(todo):
        recs = render_clips([job for job, _ in unit], str(out))
        for (job, key), rec in zip(unit, recs):
            finished(job, key, rec)
            if bar:
                bar.update(1)


#: New pools started after a worker process died (a crash in native code - Mesa/EGL, ffmpeg -
#: or a kill) before the build falls back to one job at a time.
POOL_RESTARTS = 3
#: With one job, how often the same clip may kill its worker before the build stops naming it.
CLIP_KILLS = 2


def _say(bar, msg: str) -> None:
    if bar is not None:
        bar.write(msg, file=sys.stderr)
    else:
        print(msg, file=sys.stderr, flush=True)


PR_SET_PDEATHSIG = 1          # <linux/prctl.h>


def worker_init(parent: int) -> None:
    """Initializer of every local render worker: it dies with the build process, however that
    dies (SIGKILL from the kernel when its parent ends: ``prctl(PR_SET_PDEATHSIG)``; an orphan
    would block writing to a pipe nobody reads), and a crash in native code prints the
    worker's Python stacks (faulthandler)."""
    import faulthandler
    import signal
    faulthandler.enable()
    if sys.platform.startswith("linux"):
        import ctypes
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    if os.getppid() != parent:     # the build died before the prctl took effect
        os._exit(1)


def _pool_round(pending, out: Path, finished, jobs: int, bar) -> list:
    """Run ``pending`` in one pool; return the jobs left unfinished when a worker died
    (empty when all finished). Finished clips are handed to ``finished`` as they complete."""
    import multiprocessing as mp
    left = list(pending)
    pool = ProcessPoolExecutor(max_workers=jobs, mp_context=mp.get_context("spawn"),
                               initializer=worker_init, initargs=(os.getpid(),))
    futs: dict = {}

    def done(unit, recs) -> None:
        for (job, key), rec in zip(unit, recs):
            finished(job, key, rec)
            left.remove((job, key))
            if bar:
                bar.update(1)

    try:
        for unit in sequence_units(pending):
            futs[pool.submit(render_clips, [job for job, _ in unit], str(out))] = unit
        for fut in as_completed(futs):
            try:
                recs = fut.result()
            except BrokenProcessPool:
                break
            done(futs[fut], recs)
    except BrokenProcessPool:           # it broke while jobs were still being submitted
        pass
    except BaseException:
        for f in futs:
            f.cancel()
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown(wait=True, cancel_futures=True)
    # clips that finished just before the break are kept too
    for fut, unit in futs.items():
        if unit[0] in left and fut.done() and not fut.cancelled() and fut.exception() is None:
            done(unit, fut.result())
    return left


def run_pool(todo, out: Path, finished, jobs: int, bar=None, *,
             restarts: int = POOL_RESTARTS, clip_kills: int = CLIP_KILLS) -> None:
    """Render the clips in ``jobs`` local worker processes (spawn: no inherited GL state),
    the clips of one sequence together in one worker.

    A worker that dies (a rare crash in native code, or a kill) breaks its pool: the finished
    clips are kept and a new pool renders the unfinished ones, up to ``restarts`` times; then
    one job at a time, where the sequence in flight is known. Only a sequence whose clips
    kill their worker ``clip_kills`` times stops the build, with one line naming them.
    """
    total = len(todo)
    left = list(todo)
    breaks = 0
    while left and jobs > 1 and breaks <= restarts:
        left = _pool_round(left, out, finished, jobs, bar)
        if left:
            breaks += 1
            more = (f"starting a new pool for the {len(left)} unfinished clips"
                    if breaks <= restarts else
                    f"rendering the {len(left)} unfinished clips one at a time")
            _say(bar, f"vrc: warning: a render worker process ended unexpectedly after "
                      f"{total - len(left)} of {total} clips; {more}")
    kills: dict[str, int] = {}
    while left:
        left = _pool_round(left, out, finished, 1, bar)
        if not left:
            break
        # one worker takes the sequences in order: the first one left was running
        unit = sequence_units(left)[0]
        job, name = unit[0][0], unit_name(unit)
        kills[name] = kills.get(name, 0) + 1
        if kills[name] >= clip_kills:
            raise StimuliError(
                f"clip {name} ({job.log}, cycles "
                f"{job.start_cycle}-{job.start_cycle + job.cycles}): its render worker process "
                f"died {kills[name]} times (a crash in native code - OpenGL/EGL, ffmpeg - or a "
                f"kill); the "
                f"{total - len(left)} finished clips are kept, run the same command again to "
                f"retry the rest")
        _say(bar, f"vrc: warning: the render worker process died while rendering {name}; "
                  f"trying it again ({total - len(left)} of {total} clips done)")


def executor_address(executor: str) -> str:
    """``dask://HOST:PORT`` (or a tcp/tls/inproc address) -> the scheduler's address."""
    if executor.startswith("dask://"):
        return "tcp://" + executor[len("dask://"):]
    if executor.startswith(("tcp://", "tls://", "inproc://")):
        return executor
    raise StimuliError(f"executor {executor!r}: expected dask://HOST:PORT")


def run_dask(executor: str, todo, out: Path, finished, bar=None) -> None:
    """Send the jobs to a Dask cluster: motions are made here, frames and files there."""
    try:
        from distributed import Client, as_completed as dask_completed
    except ImportError as exc:   # pragma: no cover - distributed is a dependency
        raise StimuliError(f"--executor needs dask.distributed: {exc}") from exc
    address = executor_address(executor)
    try:
        client = Client(address, timeout="10s")
    except Exception as exc:
        raise StimuliError(f"cannot connect to the Dask scheduler at {executor} ({exc})") from exc
    try:
        futs = {}
        for job, key in todo:
            motion, gw = clip_motion(job)
            fut = client.submit(render_clip_remote, job, motion, gw, pure=False,
                                key=f"vrc-clip-{job.name}-{key[:12]}")
            futs[fut] = (job, key)
        for fut in dask_completed(list(futs)):
            job, key = futs[fut]
            try:
                rec = fut.result()
            except StimuliError:
                raise
            except Exception as exc:
                raise StimuliError(f"clip {job.name} failed on the Dask cluster: {exc}") from exc
            for rel, data in rec.pop("_files").items():
                target = out / rel
                part = target.with_name(target.name + ".part")
                try:
                    part.write_bytes(data)
                    os.replace(part, target)
                except OSError as exc:
                    raise StimuliError(f"{target}: cannot write ({exc.strerror or exc})") from exc
            finished(job, key, rec)
            if bar:
                bar.update(1)
    finally:
        client.close()
