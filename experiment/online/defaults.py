"""Documented settings of the online session: site files, data server, browser, columns.

The procedure's settings (practice trials, breaks, seed, ready screen, grade scale, the
simulated participant's model) are the lab's, imported from :mod:`experiment.defaults`.
"""
from __future__ import annotations

import os
from pathlib import Path

#: The repository root (package.json and node_modules/ live here).
ROOT = Path(__file__).resolve().parents[2]
#: Where `npm ci` put jsPsych and its plugins (VRC_NODE_MODULES overrides).
NODE_MODULES = Path(os.environ.get("VRC_NODE_MODULES", ROOT / "node_modules"))
#: The web sources of the page (copied into SITE/app/).
WEB_DIR = Path(__file__).resolve().parent / "web"
#: Texts that exist only online (browser check, full screen, saving); per language.
TEXTS_DIR = Path(__file__).resolve().parent / "texts"
#: The official jsPsych packages the page uses -> file name under SITE/lib/.
JSPSYCH_PACKAGES: dict[str, str] = {
    "jspsych": "jspsych.js",
    "@jspsych/plugin-browser-check": "plugin-browser-check.js",
    "@jspsych/plugin-fullscreen": "plugin-fullscreen.js",
    "@jspsych/plugin-html-keyboard-response": "plugin-html-keyboard-response.js",
    "@jspsych/plugin-html-button-response": "plugin-html-button-response.js",
    "@jspsych/plugin-html-slider-response": "plugin-html-slider-response.js",
    "@jspsych/plugin-video-keyboard-response": "plugin-video-keyboard-response.js",
    "@jspsych/plugin-survey-text": "plugin-survey-text.js",
}
#: The jsPsych major version the page is written for.
JSPSYCH_MAJOR: int = 8

SITE_FORMAT = "vrc-online-site"
SITE_FORMAT_VERSION = 1
#: Smallest browser window the browser check accepts (pixels).
MINIMUM_WINDOW: tuple[int, int] = (640, 360)

# --- data server ---------------------------------------------------------------------------
HOST: str = "127.0.0.1"
PORT: int = 8000
#: Largest accepted POST body (a trial with its frame log of every viewing is ~20-200 KB).
MAX_POST_BYTES: int = 4 << 20
#: Online participant IDs: letters, digits, _ and - (Prolific IDs are 24 hex digits).
PARTICIPANT_PATTERN: str = r"^[A-Za-z0-9_-]{1,64}$"
SESSION_FORMAT = "vrc-session"
#: Longest free-text field accepted in a post (user agent, debrief answer, ...).
MAX_TEXT: int = 4000

#: Columns of the online trials.csv after the lab's (experiment.store.TRIAL_COLUMNS).
ONLINE_COLUMNS: tuple[str, ...] = (
    "source",                # "online"
    "user_agent",            # navigator.userAgent
    "screen",                # screen WxH@devicePixelRatio
    "window",                # browser window (viewport) WxH
    "refresh_estimate_hz",   # jsPsych browser-check's vsync_rate (requestAnimationFrame)
    "clip_start_latency_ms",  # clip trial start (end of the ready screen) -> first frame shown
    "presented_frames",      # the browser's count of frames presented (first viewing)
    "longest_gap_ms",        # longest time between two presented frames (first viewing)
    "frames_flagged",        # 1 if frames_shown < MIN_FRAME_SHARE * frames_expected (the lab's rule)
    "video_error",           # the browser's media error, if a clip could not be played
    "received_utc",          # when the server stored the row
)
#: Columns of the online frames.csv after the lab's (experiment.store.FRAME_COLUMNS).
FRAME_EXTRA_COLUMNS: tuple[str, ...] = ("presented_frames", "callback_time_s")

# --- the production server (experiment/online/server.py; docs/online.md) -------------------
#: The request header that carries a session's secret (the page keeps it in localStorage).
SECRET_HEADER: str = "X-VRC-Secret"
#: A connection must have sent its request line and headers within this time (slowloris).
HEADER_TIMEOUT_S: float = 10.0
#: A post's body must have arrived within this time (a client sending 1 byte/s is cut off).
BODY_TIMEOUT_S: float = 30.0
#: An idle keep-alive connection is closed after this time.
KEEP_ALIVE_S: float = 5.0
#: Open connections (and requests in progress) at most; beyond, 503 at once.
MAX_CONNECTIONS: int = 1000
#: Connections the kernel queues before the server accepts them.
BACKLOG: int = 2048
#: Data posts written at once per server process (threads; the others wait their turn).
WRITE_THREADS: int = 8
#: On SIGTERM: the longest wait for posts in flight to be written and answered.
GRACEFUL_S: float = 30.0
#: The lock a running `vrc online serve` holds on its --data folder (host, PID, start inside).
SERVE_LOCK_FILE: str = "online-serve.lock"
#: Security headers on every response. The site's own origin only: scripts, styles (jsPsych's
#: plugins write style attributes, hence 'unsafe-inline' for styles alone), clips (played from
#: blob: URLs of the fetched bytes), posts. No framing, no referrer (IDs are in the URL).
SECURITY_HEADERS: tuple[tuple[str, str], ...] = (
    ("Content-Security-Policy",
     "default-src 'self'; script-src 'self'; style-src 'self' 'unsafe-inline'; "
     "img-src 'self' data: blob:; media-src 'self' blob:; connect-src 'self'; "
     "font-src 'self'; object-src 'none'; base-uri 'self'; form-action 'self'; "
     "frame-ancestors 'none'"),
    ("X-Content-Type-Options", "nosniff"),
    ("Referrer-Policy", "no-referrer"),
    ("X-Frame-Options", "DENY"),
    ("Cross-Origin-Opener-Policy", "same-origin"),
    ("Cross-Origin-Resource-Policy", "same-origin"),
    ("Permissions-Policy", "camera=(), microphone=(), geolocation=()"),
    ("Cache-Control", "no-cache"),
)
