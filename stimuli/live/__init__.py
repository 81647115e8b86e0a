"""The live 3D viewer: watch a game log or a running rcssserver game in real time.

Pipeline (the paper's Figure 2, asynchronous): a *source* (a log played at 10 Hz, or the
server's monitor feed over UDP, :mod:`~stimuli.live.feed`) and the incremental *animator*
(:mod:`~stimuli.live.animator`, built on :func:`stimuli.animation.animate`) run in one
process and publish the newest animated state into a latest-value shared-memory buffer
(:mod:`~stimuli.live.latest`); the *viewer* (:mod:`~stimuli.live.viewer`, pyglet + moderngl
drawing the renderer's scene) runs in the main process and always draws the newest state:
when drawing is slow, frames are dropped, never delayed. :mod:`~stimuli.live.replay` is a
small monitor-protocol server that plays a log over UDP (tests, demos; also a real server's
life cycle); :mod:`~stimuli.live.connection` the connection state the overlay shows;
:mod:`~stimuli.live.sound` synthesises the kick sound. Settings: :mod:`~stimuli.live.defaults`.
"""
