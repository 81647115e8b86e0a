"""formats.signals: the one guard for SIGINT, SIGTERM and SIGHUP, in real processes."""
import os
import signal
import subprocess
import sys
import threading
import time

import pytest

from formats.signals import SignalGuard

CHILD = r"""
import os, signal, sys, time
from formats.signals import SignalGuard
mode = sys.argv[1]
if mode == "held":
    guard = SignalGuard(interrupt=KeyboardInterrupt)
    guard.install()
    try:
        with guard.held():
            print("writing", flush=True)
            time.sleep(1.0)                    # the parent's SIGTERM comes in here
            print("row written", flush=True)
        print("not reached", flush=True)
    except KeyboardInterrupt:
        guard.ending()
        print("interrupted by", guard.signal_name, flush=True)
        os.kill(os.getpid(), signal.SIGTERM)   # a second kill while saving: ignored
        time.sleep(0.2)
        print("saved", flush=True)
elif mode == "callback":
    stops = []
    with SignalGuard(on_signal=stops.append) as guard:
        print("ready", flush=True)
        t0 = time.monotonic()
        while len(stops) < 2 and time.monotonic() - t0 < 30:
            time.sleep(0.01)
    print("stops", stops, "first", guard.signal_name, flush=True)
    sys.exit(128 + guard.signum)
elif mode == "ignore":
    stop = []
    SignalGuard(("SIGTERM",), on_signal=lambda s: stop.append(s), ignore=("SIGINT", "SIGHUP")).install()
    print("ready", flush=True)
    t0 = time.monotonic()
    while not stop and time.monotonic() - t0 < 30:
        time.sleep(0.01)
    print("stopped cleanly", flush=True)
"""


def _child(mode):
    proc = subprocess.Popen([sys.executable, "-c", CHILD, mode], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    return proc


def test_a_signal_inside_a_write_waits_for_its_end_and_the_ending_is_not_cut():
    proc = _child("held")
    assert proc.stdout.readline().strip() == "writing"
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert out.splitlines() == ["row written", "interrupted by SIGTERM", "saved"]


def test_callback_mode_sees_every_signal_and_remembers_the_first():
    proc = _child("callback")
    assert proc.stdout.readline().strip() == "ready"
    proc.send_signal(signal.SIGHUP)
    time.sleep(0.2)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert f"stops [{int(signal.SIGHUP)}, {int(signal.SIGINT)}] first SIGHUP" in out, err
    assert proc.returncode == 128 + signal.SIGHUP


def test_ignored_signals_and_a_clean_stop():
    proc = _child("ignore")
    assert proc.stdout.readline().strip() == "ready"
    proc.send_signal(signal.SIGINT)
    proc.send_signal(signal.SIGHUP)
    time.sleep(0.3)
    assert proc.poll() is None                  # ignored: the process runs on
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0 and out.strip() == "stopped cleanly", err


def test_restore_brings_back_the_old_handlers_and_other_threads_are_left_alone():
    before = [signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)]
    guard = SignalGuard(interrupt=KeyboardInterrupt)
    assert guard.install()
    try:
        assert signal.getsignal(signal.SIGTERM) == guard._handle
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(0.5)
        assert guard.signal_name == "SIGTERM"
    finally:
        guard.restore()
    assert [signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)] == before
    installed = []
    t = threading.Thread(target=lambda: installed.append(SignalGuard().install()))
    t.start()
    t.join()
    assert installed == [False]
    assert [signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)] == before
