"""`jaxwarp correct` with our method and Shih et al., the real pipeline on a tiny clip (160x120,
8 frames, two faces, a 7x9 mesh): every mode, the two-pass full mode, --stride, --strength, the
FIR baseline, --debug with the solver's own similarities, per-frame focal files and a photo."""

import os
import re

import numpy as np
import pytest

import jaxwarp
from jaxwarp import baselines as B
from jaxwarp import video as V
from jaxwarp.cli import main
from jaxwarp.synthetic import make_scene
from jaxwarp.testing import tone_clip

MESH = ["--set", "rows=7", "--set", "cols=9"]
FAST = ["--x264-preset", "ultrafast", "--crf", "0", "--fov", "105"] + MESH


@pytest.fixture(scope="module")
def scene():
    return make_scene(160, 120, 8, heads=2, fov=105.0, seed=0, head_size=(200, 240), motion=0.3)


@pytest.fixture(scope="module")
def clip(scene, tmp_path_factory):
    path = str(tmp_path_factory.mktemp("clip") / "in.mp4")
    return tone_clip(path, list(scene.frames), width=160, height=120, fps=12)


def _debug_meshes(d):
    z = np.load(os.path.join(d, "meshes.npz"))
    return z["frame"], z["mesh"].astype(np.float64), z["grid"]


# window mode goes the same way as sequential through the command line (the Corrector tests
# cover it); each mode here costs a compile of its own
@pytest.mark.parametrize("mode", ["full", "sequential", "per_frame"])
def test_every_mode_writes_every_frame_corrected(clip, tmp_path, mode):
    out = str(tmp_path / f"{mode}.mp4")
    assert main(["correct", clip, out, "-q", "--mode", mode, "--lookahead", "2"] + FAST) == 0
    info = V.probe(out, exact_count=True)
    assert info.frame_count == 8 and info.has_audio and info.fps == 12
    a, b = V.read_video(clip).astype(int), V.read_video(out).astype(int)
    assert (np.abs(a - b).max(axis=-1) > 40).mean() > 0.005  # the faces moved
    assert sorted(os.listdir(tmp_path)) == [f"{mode}.mp4"]  # no partial file left


def test_stride_makes_fewer_solves(clip, tmp_path, capsys):
    solves = {}
    for stride in (1, 3):
        out = str(tmp_path / f"s{stride}.mp4")
        assert main(["correct", clip, out, "--mode", "sequential", "--lookahead", "2",
                     "--stride", str(stride)] + FAST) == 0
        line = [ln for ln in capsys.readouterr().err.splitlines() if "wrote" in ln][-1]
        solves[stride] = int(re.search(r"8 frames; (\d+) solve", line).group(1))
        assert V.probe(out, exact_count=True).frame_count == 8
    # stride 3: frames 0-2 once frame 2 + 2 is in, then 3-5, then the last two in finish()
    assert solves == {1: 8, 3: 3}


def test_strength_blends_the_mesh(clip, tmp_path):
    meshes = {}
    for s in ("0", "0.5", "1"):
        d = str(tmp_path / f"d{s}")
        assert main(["correct", clip, str(tmp_path / f"{s}.mp4"), "-q", "--mode", "sequential",
                     "--lookahead", "2", "--strength", s, "--debug", d, "--debug-every", "1"]
                    + FAST) == 0
        idx, meshes[s], grid = _debug_meshes(d)
        assert list(idx) == list(range(8))
    np.testing.assert_allclose(meshes["0"], np.broadcast_to(grid, meshes["0"].shape), atol=1e-4)
    np.testing.assert_allclose(meshes["0.5"] - grid, 0.5 * (meshes["1"] - grid), atol=1e-4)
    assert np.abs(meshes["1"] - grid).max() > 1.0
    # strength 0 is the identity: the same file as the input re-encoded unchanged
    ident = str(tmp_path / "perspective.mp4")
    assert main(["correct", clip, ident, "-q", "--method", "perspective"] + FAST) == 0
    np.testing.assert_array_equal(V.read_video(str(tmp_path / "0.mp4")), V.read_video(ident))


def test_shih_fir_filters_the_per_frame_meshes(clip, tmp_path):
    runs = {}
    for method in ("shih", "shih-fir"):
        d = str(tmp_path / method)
        assert main(["correct", clip, str(tmp_path / f"{method}.mp4"), "-q", "--method", method,
                     "--fir-taps", "1,2,1", "--debug", d, "--debug-every", "1"] + FAST) == 0
        runs[method] = _debug_meshes(d)[1]
        assert V.probe(str(tmp_path / f"{method}.mp4")).frame_count == 8
    np.testing.assert_allclose(runs["shih-fir"], B.fir_filter_meshes(runs["shih"], [1, 2, 1]),
                               atol=1e-3)
    assert np.abs(runs["shih-fir"] - runs["shih"]).max() > 0.01


def test_debug_plots_the_solvers_own_similarities(clip, tmp_path):
    d = tmp_path / "dbg"
    out = str(tmp_path / "o.mp4")
    assert main(["correct", clip, out, "-q", "--debug", str(d), "--debug-every", "4"]
                + FAST) == 0
    assert sorted(p.name for p in d.iterdir()) == [
        "meshes.npz", "overlay_000000.png", "overlay_000004.png", "similarity.csv",
        "similarity.png"]
    import cv2

    assert cv2.imread(str(d / "overlay_000004.png")).shape == (120, 2 * 160 + 4, 3)
    # the same video through correct_video: the CSV holds the solver's similarities, not a fit
    res = jaxwarp.correct_video(V.read_video(clip, upright=True), res_focal(clip), rows=7, cols=9)
    rows = (d / "similarity.csv").read_text().splitlines()
    assert rows[0] == "frame,track_id,a,b,tx,ty"
    got = {(int(r.split(",")[0]), int(r.split(",")[1])): [float(v) for v in r.split(",")[2:]]
           for r in rows[1:]}
    want = {(i, tid): arr[i] for tid, arr in res.similarity.items() for i in range(8)
            if np.all(np.isfinite(arr[i]))}
    assert sorted(got) == sorted(want) and len(got) >= 8
    for k in want:
        np.testing.assert_allclose(got[k], want[k], rtol=1e-4, atol=1e-4)


def res_focal(clip):
    from jaxwarp.projection import focal_from_fov

    w, h = V.probe(clip).display_size
    return focal_from_fov(105.0, h, w)


def test_focal_file_gives_each_frame_its_focal(clip, tmp_path, monkeypatch):
    seen = []
    real = jaxwarp.Corrector._prepare

    def spy(self, item):  # every frame's way in (push and the staged run): record its focal
        seen.append(item.focal)
        return real(self, item)

    monkeypatch.setattr(jaxwarp.Corrector, "_prepare", spy)
    ff = tmp_path / "zoom.txt"
    ff.write_text("# frame focal\n0 100\n7 170\n")
    assert main(["correct", clip, str(tmp_path / "o.mp4"), "--focal-file", str(ff), "-q",
                 "--mode", "sequential", "--lookahead", "2", "--x264-preset", "ultrafast"]
                + MESH) == 0
    assert np.allclose(seen, np.linspace(100, 170, 8))


def test_unknown_solver_setting_is_a_one_line_error(clip, tmp_path, capsys):
    code = main(["correct", clip, str(tmp_path / "o.mp4"), "-q", "--set", "nonsense=3"] + FAST)
    assert code == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("jaxwarp: error:") and "nonsense" in err[0]
    assert os.listdir(tmp_path) == []


def test_a_photo_gets_what_correct_image_gives(scene, tmp_path):
    photo = str(tmp_path / "photo.png")
    V.write_image(photo, scene.frames[0])
    out = str(tmp_path / "fixed.png")
    assert main(["correct", photo, out, "--focal-px", str(scene.focal), "-q"] + MESH) == 0
    want = jaxwarp.correct_image(scene.frames[0], scene.focal, rows=7, cols=9)
    np.testing.assert_array_equal(V.read_image(out), want.image)
    assert np.abs(want.meshes[0] - want.grid).max() > 0.3  # the faces were corrected
