"""experiment.screens in-process: clip playback frame counts and injected events on widgets."""
from __future__ import annotations

import pytest

from stimset_fixture import make_stimulus_set

pytestmark = [pytest.mark.xvfb]


@pytest.fixture(scope="module")
def clip40(tmp_path_factory):
    d = make_stimulus_set(tmp_path_factory.mktemp("c40") / "stim", frames=40, n_sequences=1)
    return d / "videos" / "s01_both.mp4"


@pytest.fixture()
def window(xdisplay):
    import pyglet
    pyglet.options["shadow_window"] = False
    from psychopy import visual
    win = visual.Window((480, 270), units="height", checkTiming=False, winType="pyglet")
    yield win
    win.close()


def test_clip_frames_shown_and_replay(window, clip40):
    from experiment.player import flips_per_frame
    from experiment.responders import HumanResponder
    from experiment.screens import Display, load_texts
    disp = Display(window, load_texts("en"), HumanResponder(), {"A": "#1f5fd0", "B": "#d02a1f"})
    disp.load_clip(clip40, fps=20, frames=40)
    hz = disp.refresh.hz
    per = flips_per_frame(0, hz, 20)
    for viewing in (0, 1, 2):                   # first viewing, then two reviews
        log = disp.play_clip(None, viewing)
        frames = [f.frame for f in log]
        assert frames[0] == 0 and sorted(set(frames)) == list(range(40)) and frames == sorted(frames)
        # every frame its flips of the schedule (3 each at 60 Hz; 6 or 7 where a busy machine's
        # steady flips were taken for vsync at 125 Hz), plus any held late
        assert all(frames.count(i) == flips_per_frame(i, hz, 20)
                   + sum(f.late for f in log if f.frame == i) for i in range(40)), (hz, frames)
        # the clip fills the window, so its flips leave the back buffer uncleared; the next
        # screen starts on a cleared one all the same (no frame of the clip behind its text)
        import numpy as np
        back = np.asarray(window.getMovieFrame(buffer="back"))
        window.movieFrames.clear()
        assert (back == back[0, 0]).all(), "the clip's last frame is left behind the next screen"
    disp.unload_clip()
    disp2 = Display(window, load_texts("de"), HumanResponder(), {"A": "#1f5fd0", "B": "#d02a1f"},
                    speed=4.0)
    disp2.load_clip(clip40.read_bytes(), fps=20, frames=40)
    log = disp2.play_clip(None, 0)
    assert sorted({f.frame for f in log}) == list(range(40))   # --speed 4: still every frame
    assert len(log) < 40 * per                 # but fewer flips each
    disp2.unload_clip()


def test_injected_events_reach_slider_and_keys(window):
    from psychopy import event
    from experiment import inject
    from experiment.responders import HumanResponder
    from experiment.screens import Display, load_texts
    disp = Display(window, load_texts("en"), HumanResponder(), {"A": "#1f5fd0", "B": "#d02a1f"})
    for _ in range(5):                          # let the new window's own X events arrive first
        window.flip()
    s = disp.slider
    s.reset()
    import numpy as np
    pos = np.asarray(s._ratingToPos(9), float).reshape(-1)
    inject.move(window, pos)
    for act in (inject.press, inject.release):
        act(window)
        for _ in range(2):
            s.draw()
            window.flip()
    assert s.getRating() == 9
    event.clearEvents()
    inject.key(window, "b")
    inject.key(window, "return")
    window.flip()
    assert event.getKeys() == ["b", "return"]


def test_grade_labels_sit_where_psychopys_labelled_slider_puts_its_labels(window):
    """The TextStim tick labels of the grade slider: at the places of a labelled Slider's own
    (TextBox2) labels, below the line; the slider itself draws none."""
    import numpy as np
    from psychopy import visual

    from experiment import defaults
    from experiment.screens import grade_slider, grade_ticks
    ticks = grade_ticks(0, 12)
    slider, labels = grade_slider(window, ticks, 0.03)
    ref = visual.Slider(window, labels=[str(v) for v in ticks], ticks=ticks, granularity=1,
                        size=(1.2, 0.04), pos=(0, -0.05), units="height", style="rating",
                        font=defaults.FONT, labelHeight=0.03)
    assert slider.labels is None and not slider.labelObjs
    assert [lb.text for lb in labels] == [str(v) for v in ticks] == [t.text for t in ref.labelObjs]
    want = [(p[0], p[1] - pad[1]) for p, pad in zip(ref.labelParams["pos"],
                                                   ref.labelParams["padding"])]
    assert np.allclose([lb.pos for lb in labels], want)
    assert len({float(lb.pos[1]) for lb in labels}) == 1 and labels[0].pos[1] < slider.pos[1]


def test_texts_complete_in_every_language():
    import string

    from experiment import defaults
    from experiment.screens import colour_name, load_texts
    texts = {lang: load_texts(lang) for lang in defaults.LANGS}
    keys = {lang: set(t) for lang, t in texts.items()}
    assert all(k == keys["en"] for k in keys.values()), keys
    fields = {"instructions": {"colour_a", "colour_b", "n_practice", "n_main", "clip_s"},
              "break": {"done", "total"}, "resume": {"next", "total"}, "practice_done": {"n"},
              "grade": {"team", "role"}, "team_a_role": {"colour"}, "team_b_role": {"colour"}}
    for lang, t in texts.items():
        for key, want in fields.items():
            got = {f for _, f, _, _ in string.Formatter().parse(t[key]) if f}
            assert got == want, (lang, key, got)
    assert colour_name("#0072B2", texts["en"]) == "blue" and colour_name("#E69F00", texts["de"]) == "orange"
    assert colour_name("#d02a1f", texts["de"]) == "rot"


def test_lines_draw_what_a_textstim_draws(window, monkeypatch):
    """Lines (one TextStim per text, each laid out once) puts on screen exactly the pixels of
    one TextStim whose text and position change, screen after screen."""
    import numpy as np
    from psychopy import visual
    from experiment import defaults
    from experiment.screens import Lines
    kw = dict(font=defaults.FONT, height=defaults.TEXT_HEIGHT, wrapWidth=1.3,
              color=defaults.TEXT_COLOUR, units="height")
    lines, plain = Lines(window, **kw), visual.TextStim(window, "", **kw)

    def shot(stim):
        stim.draw()
        img = np.asarray(window.getMovieFrame(buffer="back"))
        window.movieFrames.clear()
        window.flip()
        return img

    screens = [("How skilful is team A?", (0, 0.2)), ("Ready? Press space.", (0, 0)),
               ("How skilful is team A?", (0, 0.25)), ("", (0, 0)), ("Ready? Press space.", (0.1, 0))]
    for text, pos in screens:
        lines.text, lines.pos = text, pos
        plain.text, plain.pos = text, pos
        a, b = shot(lines), shot(plain)
        assert lines.text == text and (a == b).all(), text
        assert (a != a[0, 0]).any() == bool(text)        # a text shows, the empty one does not
    assert len(lines._stims) == 3                          # each text laid out once
    monkeypatch.setattr(Lines, "KEEP", 2)
    few = Lines(window, **kw)
    for text in ("one", "two", "three", "one"):
        few.text = text
        few.draw()
    assert list(few._stims) == ["three", "one"]             # the least recently shown went
    window.flip()
