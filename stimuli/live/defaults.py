"""Settings of the live viewer (one documented place).

Times in seconds, rates in Hz, sizes in pixels.
"""
from __future__ import annotations

#: rcssserver's monitor port and the monitor protocol version asked for in the handshake
#: ``(dispinit version N)``: 4 sends ULG5-style show entries, 5 ULG6-style (focus point,
#: 12 command counters). Both are read by the log reader's text parser.
MONITOR_PORT = 6000
MONITOR_VERSION = 5
#: No datagram from the server for this long: send the handshake again (the server was
#: restarted or dropped us); doubles as the client's keep-alive.
KEEPALIVE_S = 2.0
#: Largest datagram read (a 22-player show is about 5 kB).
RECV_BYTES = 65536

#: The server's simulation step: one show message per step.
STEP_S = 0.1
#: Look-ahead of the live animation in steps (3 = 0.3 s): the animator finalises step
#: ``newest - LOOKAHEAD_STEPS`` so that smoothing and kick preparation can see ahead.
#: The paper's delay is 0.2-0.5 s. Measured against animating with the whole game known
#: (11-vs-11 log, 100 steps): with 2 steps a kick's root shift can start late (a 1.3 m jump
#: of one joint in one frame, 0.92 m at most with full knowledge); with 3 the per-frame
#: motion is that of the full-knowledge animation (median joint difference 1 mm).
LOOKAHEAD_STEPS = 3
#: Steps of game history kept in each incremental animation window (before the first new
#: step): covers the animation engine's pre-roll so the gait phase chains seamlessly.
HISTORY_STEPS = 16
#: Chained windows agree in gait phase at this many cycles after a window's first frame
#: (past the frames whose smoothing sees the window's edge).
SEAM_CYCLES = 4
#: Log playback: steps animated ahead in one call (all data are known).
PLAYBACK_CHUNK = 10

#: Window size and title.
WINDOW_SIZE = (1280, 720)
TITLE = "Virtual RoboCup - live 3D viewer"
#: Seek step of the arrow keys and the playback speeds the +/- keys step through.
SEEK_S = 5.0
SPEEDS = (0.25, 0.5, 1.0, 2.0, 4.0, 8.0)
#: The status line is refreshed this often (its rates are averaged over this window).
STATUS_S = 1.0

#: Team colours in the viewer: the left team shows colour A, the right team colour B (the
#: renderer's role colours; the viewer does not know who attacks).
#: Stamina cue: a small bar above each head, green (full) to red (empty), toggled by key.
STAMINA_BAR = (0.5, 0.08, 0.08)   # full length, width, height (m)
STAMINA_LIFT = 0.35               # above the head joint (m)

#: Free orbit camera: start distance, elevation and azimuth; mouse sensitivity.
ORBIT = {"distance": 70.0, "elevation": 35.0, "azimuth": -90.0, "deg_per_px": 0.3,
         "zoom_per_click": 0.9, "fov": 45.0}
#: Live cameras follow the ball with an exponential filter of this time constant
#: (the offline renderer smooths the whole clip without lag; live, only the past is known).
CAMERA_SMOOTH_S = 0.5
#: The corner camera changes ends when the ball is this far into the other half.
CORNER_SWITCH_M = 10.0

#: Kick sound.
SOUND_RATE = 44100
KICK_SOUND_S = 0.12
KICK_SOUND_LEVEL = 0.6

#: Connection states (stimuli/live/connection.py): the server counts as silent after this
#: long without a datagram (it sends one show per 0.1 s step); 'reconnected' is shown this long.
SILENT_S = 1.0
RECONNECTED_S = 3.0
#: No show for this long (or the play mode went to time_over): the look-ahead is given up and
#: the last shows of the game are animated and drawn.
FLUSH_S = 0.4
#: The record is re-published at least this often, so that the overlay's state, rates and
#: silence counter stay current when no frame is due.
HEARTBEAT_S = 0.25
#: A message (e.g. 'seek is not possible on a live game') stays in the status line this long.
MESSAGE_S = 4.0
#: --pace realtime: input faster than this (shows/s over the last 2 s) is a synchronous (or
#: fast-forwarding) server: its game is shown at 10 steps/s and buffered ahead. A backlog of
#: up to BACKLOG_S seconds at normal input rates is a burst and is skipped (the newest shown).
FAST_INPUT_HZ = 15.0
BACKLOG_S = 1.0
#: Without --wait, no datagram from the server within this many seconds ends the viewer
#: (exit status 2).
CONNECT_TIMEOUT_S = 10.0
#: Adaptive quality (viewer): the frame budget (s) and the antialiasing / render-scale steps
#: tried in turn when the median draw time over the last ADAPT_FRAMES frames misses it; one
#: step back up once it stays under UPGRADE_SHARE of the budget for ADAPT_UP_S seconds.
FRAME_BUDGET_S = 1.0 / 30.0
QUALITY_STEPS = (("msaa4", 1.0), ("msaa2", 1.0), ("none", 1.0), ("none", 0.75),
                 ("none", 0.5))
ADAPT_FRAMES = 12
UPGRADE_SHARE = 0.7
ADAPT_UP_S = 4.0
