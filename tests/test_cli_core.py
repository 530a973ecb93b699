"""`jaxwarp correct` with our method and Shih et al., on a stand-in core (tests/cli_fakes.py):
the streaming plumbing, the two-pass full mode, --strength and the FIR baseline."""

import numpy as np
import pytest

import cli_fakes
from jaxwarp import video as V
from jaxwarp.cli import main
from jaxwarp.testing import tone_clip

FAST = ["-q", "--x264-preset", "ultrafast", "--crf", "0", "--fov", "100"]


@pytest.fixture
def fake(monkeypatch):
    cli_fakes.install(monkeypatch)
    return cli_fakes


@pytest.fixture
def clip(tmp_path):
    # A frame with a bright column at x = 20 so the fake's horizontal shift is measurable.
    frames = []
    for i in range(11):
        f = np.full((48, 64, 3), 30, np.uint8)
        f[:, 20:22] = 250
        frames.append(f)
    return tone_clip(str(tmp_path / "in.mp4"), frames, fps=12)


def _column(path):
    """Per frame, the x of the bright column."""
    v = V.read_video(path).astype(float).mean(axis=(1, 3))
    return np.argmax(v, axis=1)


@pytest.mark.parametrize("mode", ["full", "window", "sequential", "per_frame"])
def test_every_mode_writes_every_frame_with_its_mesh(fake, clip, tmp_path, mode):
    out = str(tmp_path / f"{mode}.mp4")
    assert main(["correct", clip, out, "--mode", mode, "--lookahead", "3"] + FAST) == 0
    info = V.probe(out, exact_count=True)
    assert info.frame_count == 11 and info.has_audio and info.fps == 12
    assert np.all(_column(out) == 20 + int(fake.SHIFT))


def test_stride_reaches_the_streaming_solver(fake, clip, tmp_path):
    fake.StreamingSolver.runs = []
    out = str(tmp_path / "stride.mp4")
    assert main(["correct", clip, out, "--mode", "sequential", "--lookahead", "3", "--stride",
                 "2"] + FAST) == 0
    assert V.probe(out, exact_count=True).frame_count == 11
    assert fake.StreamingSolver.runs[:3] == [[0, 1], [2, 3], [4, 5]]


@pytest.mark.parametrize("strength, shift", [(0.0, 0), (0.5, 3), (1.0, 6)])
def test_strength_blends_the_mesh(fake, clip, tmp_path, strength, shift):
    out = str(tmp_path / "s.mp4")
    assert main(["correct", clip, out, "--mode", "window", "--strength", str(strength)]
                + FAST) == 0
    assert np.all(_column(out) == 20 + shift)


def test_shih_fir_filters_the_per_frame_meshes(fake, clip, tmp_path, monkeypatch):
    monkeypatch.setattr(fake, "WOBBLE", 8.0)  # odd frames shift 14 px, even frames 6 px
    a, b = str(tmp_path / "shih.mp4"), str(tmp_path / "fir.mp4")
    assert main(["correct", clip, a, "--method", "shih"] + FAST) == 0
    assert main(["correct", clip, b, "--method", "shih-fir", "--fir-taps", "1,2,1"] + FAST) == 0
    raw, fir = _column(a), _column(b)
    assert list(raw[:4]) == [26, 34, 26, 34]
    # Interior frames: (1*x[n-1] + 2*x[n] + 1*x[n+1]) / 4 = 30 for both parities.
    assert np.all(fir[1:-1] == 30)
    assert V.probe(b).frame_count == 11


def test_debug_dir_has_overlays_plot_and_meshes(fake, clip, tmp_path):
    d = tmp_path / "dbg"
    out = str(tmp_path / "o.mp4")
    assert main(["correct", clip, out, "--debug", str(d), "--debug-every", "5"] + FAST) == 0
    names = sorted(p.name for p in d.iterdir())
    assert names == ["meshes.npz", "overlay_000000.png", "overlay_000005.png",
                     "overlay_000010.png", "similarity.csv", "similarity.png"]
    import cv2

    ov = cv2.imread(str(d / "overlay_000005.png"))
    assert ov.shape == (48, 64 * 2 + 4, 3)
    rows = (d / "similarity.csv").read_text().splitlines()
    assert rows[0] == "frame,track_id,a,b,tx,ty" and len(rows) == 1 + 11
    z = np.load(d / "meshes.npz")
    assert list(z["frame"]) == [0, 5, 10] and z["mesh"].shape == (3, 5, 7, 2)


def test_unknown_solver_setting_is_a_one_line_error(fake, clip, tmp_path, capsys):
    code = main(["correct", clip, str(tmp_path / "o.mp4"), "--set", "nonsense=3"] + FAST)
    assert code == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("jaxwarp: error:")


def test_focal_file_gives_each_frame_its_focal(fake, clip, tmp_path, monkeypatch):
    seen = []
    real = fake.frame_data
    monkeypatch.setattr("jaxwarp.frame_data", lambda cfg, f, *a: seen.append(f) or real(cfg, f, *a))
    ff = tmp_path / "zoom.txt"
    ff.write_text("# frame focal\n0 100\n10 200\n")
    out = str(tmp_path / "o.mp4")
    assert main(["correct", clip, out, "--focal-file", str(ff), "-q", "--mode", "window",
                 "--x264-preset", "ultrafast"]) == 0
    assert np.allclose(seen, np.linspace(100, 200, 11))
