"""`jaxwarp.Corrector`, the one pipeline: what push and finish emit, full mode's frames given
again, observers, strength, the baselines and reset(). Faces, masks and lines are given (no
perception model runs) except where perception itself is the point."""

import numpy as np
import pytest

import jaxwarp
from jaxwarp import baselines as B
from jaxwarp.synthetic import make_scene

MESH = dict(rows=7, cols=9)


@pytest.fixture(scope="module")
def scene():
    return make_scene(160, 120, 5, heads=2, fov=105.0, seed=0, head_size=(200, 240), motion=0.3)


def _push_all(c, sc, n=None, **kw):
    out = []
    for i in range(n or sc.n_frames):
        out.append([r.index for r in c.push(sc.frames[i], sc.focal, faces=sc.faces[i],
                                             mask=sc.masks[i], lines=sc.lines[i], meta=i, **kw)])
    return out


def test_sequential_emits_each_frame_after_its_lookahead(scene):
    c = jaxwarp.Corrector(mode="sequential", lookahead=2, **MESH)
    assert _push_all(c, scene) == [[], [], [0], [1], [2]]
    rest = list(c.finish())
    assert [r.index for r in rest] == [3, 4]
    r = rest[-1]
    assert r.frame.shape == (120, 160, 3) and r.frame.dtype == np.uint8
    assert r.mesh.shape == (7, 9, 2) and r.info.meta == 4
    np.testing.assert_array_equal(r.info.source, scene.frames[4])
    assert c.stats.frames_in == c.stats.frames_out == 5 and c.stats.solves == 5
    assert sorted(r.info.similarity) == [t for t, *_ in scene.faces[4]]


def test_full_mode_renders_the_frames_given_again(scene):
    kept = jaxwarp.Corrector(mode="full", **MESH)
    _push_all(kept, scene)
    a = list(kept.finish())
    again = jaxwarp.Corrector(mode="full", keep_frames=False, **MESH)
    assert _push_all(again, scene) == [[]] * 5 and again.needs_frames_again
    b = list(again.finish(frames_again=((f, ("again", i)) for i, f in enumerate(scene.frames))))
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x.frame, y.frame)
        np.testing.assert_array_equal(x.mesh, y.mesh)
    assert b[3].info.meta == ("again", 3)
    assert np.abs(a[2].mesh - kept.grid).max() > 1.0  # the faces were corrected
    meshes_only = jaxwarp.Corrector(mode="full", keep_frames=False, **MESH)
    _push_all(meshes_only, scene)
    c = list(meshes_only.finish())
    assert all(r.frame is None for r in c)
    np.testing.assert_array_equal(np.stack([r.mesh for r in c]), np.stack([r.mesh for r in a]))


@pytest.mark.parametrize("count", [3, 6])
def test_frames_given_again_must_be_as_many_as_pushed(scene, count):
    c = jaxwarp.Corrector(mode="full", keep_frames=False, **MESH)
    _push_all(c, scene)
    frames = list(scene.frames) + [scene.frames[0]]
    with pytest.raises(ValueError, match="frames_again"):
        list(c.finish(frames_again=frames[:count]))


def test_correct_video_is_the_corrector_loop(scene):
    c = jaxwarp.Corrector(mode="window", past=1, lookahead=1, **MESH)
    _push_all(c, scene)
    recs = sorted(list(c.finish()) + [], key=lambda r: r.index)
    res = jaxwarp.correct_video(scene.frames, scene.focal, faces=scene.faces, masks=scene.masks,
                                lines=scene.lines, mode="window", past=1, lookahead=1, **MESH)
    assert len(recs) < 5  # the rest came out of push
    np.testing.assert_array_equal(res.meshes[-len(recs):], np.stack([r.mesh for r in recs]))


class _Seen(jaxwarp.Observer):
    def __init__(self):
        self.calls = []

    def started(self, corrector):
        self.calls.append(("started", corrector.grid.shape))

    def pushed(self, index, frame, info, mask):
        self.calls.append(("pushed", index, mask is not None))

    def finishing(self, corrector):
        self.calls.append(("finishing",))

    def emitted(self, record):
        self.calls.append(("emitted", record.index, dict(record.info.similarity)))

    def finished(self, stats):
        self.calls.append(("finished", stats.frames_out))


def test_observers_see_every_frame_with_the_solver_similarity(scene, tmp_path):
    from jaxwarp.debug import DebugWriter

    seen = _Seen()
    dbg = DebugWriter(str(tmp_path / "dbg"), every=2)
    c = jaxwarp.Corrector(mode="full", observers=[seen, dbg], **MESH)
    _push_all(c, scene)
    list(c.finish())
    kinds = [k[0] for k in seen.calls]
    assert kinds == ["started"] + ["pushed"] * 5 + ["finishing"] + ["emitted"] * 5 + ["finished"]
    assert seen.calls[0] == ("started", (7, 9, 2)) and seen.calls[1] == ("pushed", 0, True)
    res = jaxwarp.correct_video(scene.frames, scene.focal, faces=scene.faces, masks=scene.masks,
                                lines=scene.lines, **MESH)
    for call in seen.calls[7:12]:
        _, i, sim = call
        for tid, row in sim.items():
            np.testing.assert_allclose(row, res.similarity[tid][i])
    assert dbg.solver_similarity
    for tid, arr in dbg.similarity(5).items():
        np.testing.assert_allclose(arr, res.similarity[tid])
    assert sorted(p.name for p in (tmp_path / "dbg").iterdir()) == [
        "meshes.npz", "overlay_000000.png", "overlay_000002.png", "overlay_000004.png",
        "similarity.csv", "similarity.png"]


def test_strength_blends_the_mesh_toward_the_grid(scene):
    meshes = {}
    for s in (0.0, 0.5, 1.0):
        c = jaxwarp.Corrector(mode="full", strength=s, **MESH)
        _push_all(c, scene)  # all 5 frames: the block of the full-mode test (one compile)
        recs = list(c.finish())
        meshes[s] = np.stack([r.mesh for r in recs])
        if s == 0.0:
            np.testing.assert_array_equal(recs[0].frame, scene.frames[0])
    g = c.grid
    np.testing.assert_array_equal(meshes[0.0], np.broadcast_to(g, meshes[0.0].shape))
    np.testing.assert_allclose(meshes[0.5] - g, 0.5 * (meshes[1.0] - g), atol=1e-9)


def test_global_projection_and_shih_fir(scene):
    c = jaxwarp.Corrector(method="stereographic")
    (r,) = c.push(scene.frames[0], scene.focal)
    gw = B.GlobalWarp("stereographic", 120, 160)
    np.testing.assert_array_equal(r.frame, gw(scene.frames[0], scene.focal))
    np.testing.assert_allclose(r.mesh, gw.mesh(scene.focal, *c.grid.shape[:2]))
    shih = jaxwarp.Corrector(method="shih", **MESH)
    fir = jaxwarp.Corrector(method="shih-fir", fir_taps=[1, 2, 1], **MESH)
    assert _push_all(shih, scene) == [[0], [1], [2], [3], [4]]  # per frame: no delay
    assert _push_all(fir, scene) == [[], [0], [1], [2], [3]]  # one frame of FIR delay
    raw = np.stack([shih.push(f, scene.focal, faces=fc, mask=m, lines=ln)[0].mesh for f, fc, m, ln
                    in zip(scene.frames, scene.faces, scene.masks, scene.lines)])
    assert np.abs(raw - shih.grid).max() > 1.0
    recs = list(fir.finish())
    assert [r.index for r in recs] == [4] and recs[0].info.similarity == {}
    # the same per-frame solves, filtered: the last frame is (x3 + 2 x4) / 3
    np.testing.assert_allclose(recs[0].mesh, (raw[3] + 2 * raw[4]) / 3, atol=0.01)


def test_push_after_finish_and_frames_of_another_size(scene):
    c = jaxwarp.Corrector(mode="sequential", lookahead=2, **MESH)
    _push_all(c, scene, 1)
    with pytest.raises(ValueError, match="frame 1 is 80x60"):
        c.push(scene.frames[0][:60, :80], scene.focal)
    list(c.finish())
    with pytest.raises(RuntimeError, match="reset"):
        c.push(scene.frames[0], scene.focal)


def test_reset_keeps_the_models_and_the_compiled_solves():
    sc = make_scene(160, 120, 3, heads=2, fov=105.0, seed=1, head_size=(200, 240), motion=0.3)
    c = jaxwarp.Corrector(mode="sequential", lookahead=2, face_expand=2.5, **MESH)
    for f in sc.frames:
        c.push(f, sc.focal)
    first = list(c.finish())
    p = c.perception
    assert p is not None and p.box_scale == 2.5  # the config's face expansion reaches the lines
    c.reset()
    for f in sc.frames:
        c.push(f, sc.focal)
    second = list(c.finish())
    assert c.perception is p and c.stats.compiles == 0
    for a, b in zip(first, second):
        np.testing.assert_array_equal(a.mesh, b.mesh)
