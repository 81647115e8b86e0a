"""Render settings with their defaults, in one documented place.

Every value here that changes a frame is written into a stimulus set's manifest
(``settings``), so a set can be rebuilt exactly.
"""
from __future__ import annotations

#: Frames per second of every clip: the animation's 20 Hz, exactly 2 frames per cycle.
FPS = 20
#: Default output resolution (width, height) in pixels.
RESOLUTION = (1280, 720)

#: Team colours by ROLE, never by team (sRGB hex). Team A is always the defending team,
#: team B the attacking team. Blue vs orange stays distinct under the common colour-vision
#: deficiencies (protan, deutan and tritan simulations keep them apart in lightness and hue);
#: both stand out from the green pitch. Values from the Okabe-Ito palette.
TEAM_COLOURS = {"A": "#0072B2", "B": "#E69F00"}
#: Shorts (legs) are a darker shade of the shirt, so body parts stay legible.
SHORTS_DARKEN = 0.55
#: Skin (head, neck) and boots, the same for both teams.
SKIN_COLOUR = "#E0AC8A"
BOOT_COLOUR = "#202020"
BALL_COLOUR = "#F4F4F4"
#: The ball is drawn at least this big (metres; a FIFA size-5 ball): rcssserver's 0.085 m
#: ball is hard to see from the corner. Its centre is raised so that it still rests on the
#: ground.
BALL_MIN_RADIUS = 0.11

#: Pitch (FIFA dimensions, metres; rcssserver uses the same field but a wider goal).
PITCH_LENGTH = 105.0
PITCH_WIDTH = 68.0
LINE_WIDTH = 0.12
CENTRE_CIRCLE_R = 9.15
PENALTY_AREA_DEPTH = 16.5
PENALTY_AREA_WIDTH = 40.32
GOAL_AREA_DEPTH = 5.5
GOAL_AREA_WIDTH = 18.32
PENALTY_SPOT_DIST = 11.0
CORNER_ARC_R = 1.0
#: rcssserver's goal is 14.02 m wide (server_param goal_width; used when the log has none).
GOAL_WIDTH = 14.02
GOAL_HEIGHT = 2.44
GOAL_DEPTH = 2.0
POST_WIDTH = 0.12
#: Net mesh cell and cord width (metres).
NET_CELL = 0.15
NET_CORD = 0.025

GRASS_COLOURS = ("#3C8C3A", "#357F34")   # alternating mowing stripes
STRIPE_LENGTH = 5.25                        # 20 stripes over the pitch's length
SURROUND_COLOUR = "#2F6E2E"                 # grass outside the lines
FAR_GROUND_COLOUR = "#3E6B3B"               # beyond the surround, towards the horizon
SKY_COLOURS = ("#9CC4E8", "#E4EEF6")        # zenith, horizon

#: Sun: direction the light travels (world frame, see camera.py), ambient level.
SUN_DIRECTION = (0.25, 0.35, -1.0)
AMBIENT = 0.62
SHADOW_STRENGTH = 0.45
#: soft shadows: penumbra half-width at the ground (m) and its growth per metre of height
SHADOW_PENUMBRA = (0.03, 0.07)

#: Antialiasing of edges: "msaa4" (4x multisampling, resolved by a shader), "msaa2" or
#: "none". Field lines and nets are antialiased analytically in their shaders in any case.
ANTIALIAS = "msaa4"
#: Every antialiasing mode (the one list the commands' choices= and the study's checks use).
ANTIALIAS_MODES = ("msaa4", "msaa2", "none")

#: Cameras (metres, seconds, degrees). See :mod:`stimuli.render.camera`.
CAMERA = "corner"
CAMERA_SETTINGS = {
    # corner: beyond the corner flag to the right of the defending team's goal as seen from
    # behind that goal; 'back' = behind the goal line, 'side' = outside the touch line.
    "corner": {"back": 6.0, "side": 6.0, "height": 11.0, "fov_min": 18.0, "fov_max": 50.0,
               "view_span": 45.0, "smooth_s": 0.6},
    # broadcast: a side camera on the stand (the 2D monitor's lower side), panning with the ball.
    "broadcast": {"x": 0.0, "distance": 28.0, "height": 16.0, "fov_min": 18.0, "fov_max": 45.0,
                  "view_span": 50.0, "smooth_s": 0.6},
    # player: eye at the head joint, looking along the head's yaw, slightly down.
    "player": {"fov": 75.0, "pitch": -12.0, "smooth_s": 0.15},
    "free": {"fov": 45.0},
    "top": {"height": 120.0, "fov": 42.0},
}
#: Near and far clip planes (metres).
NEAR, FAR = 0.1, 600.0

#: Video encoding (libx264 through the ffmpeg binary of imageio-ffmpeg). "ultrafast" at CRF 18
#: costs about 5 ms of CPU a 1280x720 frame of these scenes against 10 ms for "superfast" and
#: 17 ms for "veryfast", with the same fidelity (SSIM against the rendered frames: mean 0.9985,
#: lowest 0.9976, superfast 0.9975) in files about 1.7 times as big (no CABAC, deblocking or
#: B-frames, which also makes them cheaper to decode). On a 2-core machine the encoder is half
#: the CPU of a clip. Any preset can be chosen per build.
VIDEO_CODEC = "libx264"
VIDEO_PRESET = "ultrafast"
VIDEO_CRF = 18
PIXEL_FORMAT = "yuv420p"

#: Kick sound (synthesised; no sample files): sample rate, duration and level.
SOUND_RATE = 44100
KICK_SOUND_S = 0.12
KICK_SOUND_LEVEL = 0.8

#: Contact sheet thumbnail width in pixels.
THUMB_WIDTH = 320
