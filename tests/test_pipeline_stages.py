"""`Corrector.run` with the stages in threads: the same frames and meshes as the serial loop in
every mode, and an error in any stage raised once on the caller's thread, after the frames
before it, with every stage's thread stopped."""

import contextlib
import threading

import numpy as np
import pytest

import jaxwarp
from jaxwarp import FrameInput
from jaxwarp.render import Renderer
from jaxwarp.solve import MeshSolver
from jaxwarp.synthetic import make_scene

MESH = dict(rows=7, cols=9)
STAGES = {"jaxwarp-decode", "jaxwarp-perceive", "jaxwarp-solve", "jaxwarp-decode-again"}


@pytest.fixture(scope="module")
def scene():
    return make_scene(160, 120, 6, heads=2, fov=105.0, seed=0, head_size=(200, 240), motion=0.3)


def _inputs(sc, given=True, bad_at=None):
    for i in range(sc.n_frames):
        if i == bad_at:
            raise OSError(f"cannot decode frame {i}")
        if given:
            yield FrameInput(sc.frames[i], sc.focal, sc.faces[i], sc.masks[i], sc.lines[i],
                             meta=i)
        else:
            yield FrameInput(sc.frames[i], sc.focal, meta=i)


def _stage_threads():
    return [t.name for t in threading.enumerate() if t.name in STAGES]


def _run(sc, staged, mode, given=True, **kw):
    c = jaxwarp.Corrector(mode=mode, **MESH, **kw)
    with contextlib.closing(c.run(_inputs(sc, given), staged=staged)) as run:
        return c, list(run)


def _same(a, b):
    assert [r.index for r in a] == [r.index for r in b]
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x.mesh, y.mesh)
        np.testing.assert_array_equal(x.frame, y.frame)
        assert x.info.meta == y.info.meta and x.info.faces == y.info.faces


@pytest.mark.parametrize("mode, kw", [("sequential", dict(lookahead=2)),
                                      ("window", dict(past=1, lookahead=2)),
                                      ("full", {}), ("per_frame", {})])
def test_the_staged_run_is_the_serial_loop(scene, mode, kw):
    c1, serial = _run(scene, False, mode, **kw)
    c2, staged = _run(scene, True, mode, **kw)
    assert [r.index for r in serial] == list(range(scene.n_frames))
    _same(serial, staged)
    assert c1.stats.frames_in == c2.stats.frames_in == c1.stats.frames_out == c2.stats.frames_out
    assert c2.stats.solves == c1.stats.solves > 0
    assert {"frame data", "solve", "render", "decode"} <= set(c2.stats.seconds)
    assert not _stage_threads()


def test_the_staged_run_perceives_what_is_not_given_as_push_does(scene):
    c1 = jaxwarp.Corrector(mode="sequential", lookahead=2, **MESH)
    pushed = [r for x in _inputs(scene, given=False)
              for r in c1.push(x.frame, x.focal, meta=x.meta)] + list(c1.finish())
    c2, staged = _run(scene, True, "sequential", given=False, lookahead=2)
    _same(pushed, staged)
    seconds = c2.stats.seconds
    assert {"perception", "face detection", "segmentation", "lines"} <= set(seconds)
    assert seconds["perception"] >= seconds["segmentation"] > 0


def test_full_mode_renders_the_frames_given_again_in_a_thread(scene):
    out = []
    for staged in (False, True):
        c = jaxwarp.Corrector(mode="full", keep_frames=False, **MESH)
        again = ((f, ("again", i)) for i, f in enumerate(scene.frames))
        with contextlib.closing(c.run(_inputs(scene), frames_again=again, staged=staged)) as r:
            out.append(list(r))
        assert "frames again" in c.stats.seconds
    _same(*out)
    assert out[1][4].info.meta == ("again", 4) and out[1][4].frame is not None


def _failing(monkeypatch, where):
    """Make one stage fail at its 4th frame; returns the exception type it raises."""
    calls = {"n": 0}

    def once(real):
        def f(*a, **k):
            calls["n"] += 1
            if calls["n"] == 4:
                raise ArithmeticError(f"{where} failed")
            return real(*a, **k)
        return f

    if where == "solve":
        monkeypatch.setattr(MeshSolver, "push", once(MeshSolver.push))
    elif where == "render":
        monkeypatch.setattr(Renderer, "render", once(Renderer.render))
    elif where == "perception":
        monkeypatch.setattr(jaxwarp.Corrector, "_perceive", once(jaxwarp.Corrector._perceive))
    return ArithmeticError


@pytest.mark.parametrize("where", ["decode", "perception", "solve", "render"])
def test_an_error_in_any_stage_is_raised_once_after_the_frames_before_it(scene, monkeypatch,
                                                                          where):
    exc = OSError if where == "decode" else _failing(monkeypatch, where)
    c = jaxwarp.Corrector(mode="sequential", lookahead=1, **MESH)
    got, raised = [], []
    run = c.run(_inputs(scene, bad_at=3 if where == "decode" else None), staged=True)
    with contextlib.closing(run):
        try:
            for rec in run:
                got.append(rec.index)
        except exc as e:
            raised.append(e)
    assert len(raised) == 1 and ("decode" in str(raised[0]) or where in str(raised[0]))
    # the frames whose stages all ran before the failure came out, in order, and no others
    assert got == list(range(len(got))) and len(got) <= 3
    assert list(run) == []  # raised once: the run is over
    assert not _stage_threads()


def test_an_error_in_the_frames_given_again_is_raised_once(scene):
    def again():
        for i, f in enumerate(scene.frames):
            if i == 2:
                raise OSError("the second pass could not decode frame 2")
            yield f

    c = jaxwarp.Corrector(mode="full", keep_frames=False, **MESH)
    got = []
    with pytest.raises(OSError, match="second pass"):
        with contextlib.closing(c.run(_inputs(scene), frames_again=again())) as run:
            for rec in run:
                got.append(rec.index)
    assert got == [0, 1] and not _stage_threads()


def test_leaving_early_stops_every_stage(scene):
    c = jaxwarp.Corrector(mode="sequential", lookahead=1, **MESH)
    with contextlib.closing(c.run(_inputs(scene))) as run:
        first = next(run)
    assert first.index == 0 and not _stage_threads()


def test_a_run_with_no_frames_is_an_error():
    c = jaxwarp.Corrector(mode="sequential", **MESH)
    with pytest.raises(ValueError, match="no frames"):
        list(c.run(iter(())))
