"""Where clip jobs run: in this process, a local process pool (spawn), or a Dask cluster.

Every runner takes ``todo`` (a list of ``(ClipJob, key)``) and calls ``finished(job, key, rec)``
in this process for each clip as it completes, and ``bar.update(1)`` where a bar is given.
"""
from __future__ import annotations

import os
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

from stimuli.errors import StimuliError
from stimuli.stimset.clip import clip_motion, render_clip, render_clip_remote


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


def run_serial(todo, out: Path, finished, bar=None) -> None:
    """Render the clips one after the other in this process."""
    for job, key in todo:
        finished(job, key, render_clip(job, str(out)))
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
    try:
        for job, key in pending:
            futs[pool.submit(render_clip, job, str(out))] = (job, key)
        for fut in as_completed(futs):
            job, key = futs[fut]
            try:
                rec = fut.result()
            except BrokenProcessPool:
                break
            finished(job, key, rec)
            left.remove((job, key))
            if bar:
                bar.update(1)
    except BrokenProcessPool:           # it broke while jobs were still being submitted
        pass
    except BaseException:
        for f in futs:
            f.cancel()
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown(wait=True, cancel_futures=True)
    # clips that finished just before the break are kept too
    for fut, (job, key) in futs.items():
        if (job, key) in left and fut.done() and not fut.cancelled() and fut.exception() is None:
            finished(job, key, fut.result())
            left.remove((job, key))
            if bar:
                bar.update(1)
    return left


def run_pool(todo, out: Path, finished, jobs: int, bar=None, *,
             restarts: int = POOL_RESTARTS, clip_kills: int = CLIP_KILLS) -> None:
    """Render the clips in ``jobs`` local worker processes (spawn: no inherited GL state).

    A worker that dies (a rare crash in native code, or a kill) breaks its pool: the finished
    clips are kept and a new pool renders the unfinished ones, up to ``restarts`` times; then
    one job at a time, where the clip in flight is known. Only a clip that kills its worker
    ``clip_kills`` times stops the build, with one line naming it.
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
        job = left[0][0]          # one worker takes the jobs in order: this one was running
        kills[job.name] = kills.get(job.name, 0) + 1
        if kills[job.name] >= clip_kills:
            raise StimuliError(
                f"clip {job.name} ({job.log}, cycles {job.start_cycle}-"
                f"{job.start_cycle + job.cycles}): its render worker process died "
                f"{kills[job.name]} times (a crash in native code - OpenGL/EGL, ffmpeg - or a "
                f"kill); the "
                f"{total - len(left)} finished clips are kept, run the same command again to "
                f"retry the rest")
        _say(bar, f"vrc: warning: the render worker process died while rendering {job.name}; "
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
