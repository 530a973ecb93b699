"""--undistort: OpenCV pinhole and fisheye lens models as a pre-step."""

import json

import cv2
import numpy as np
import pytest

from jaxwarp import video as V
from jaxwarp.cli import CLIError, Undistorter, main
from jaxwarp.testing import tone_clip

W, H = 96, 64
K = np.array([[80.0, 0, W / 2 - 0.5], [0, 80.0, H / 2 - 0.5], [0, 0, 1]])


def test_zero_distortion_is_the_identity():
    u = Undistorter(K, np.zeros(5), W, H)
    img = np.random.default_rng(0).integers(0, 255, (H, W, 3), np.uint8)
    assert u.focal == pytest.approx(80.0, rel=0.02)
    inner = (slice(4, -4), slice(4, -4))
    assert np.abs(u(img)[inner].astype(int) - img[inner].astype(int)).mean() < 2


@pytest.mark.parametrize("fisheye", [False, True])
def test_map_sends_each_undistorted_pixel_to_its_distorted_source(fisheye):
    D = np.array([-0.2, 0.05, 0.0, 0.0]) if fisheye else np.array([-0.25, 0.08, 0.001, 0.0, 0.0])
    u = Undistorter(K, D, W, H, fisheye=fisheye, balance=0.0)
    # Principal point at the frame centre (jaxwarp's optical centre).
    assert u.newK[0, 2] == pytest.approx(W / 2 - 0.5) and u.newK[1, 2] == pytest.approx(H / 2 - 0.5)
    ys, xs = np.mgrid[8:H - 8:9, 8:W - 8:11]
    rays = np.stack([(xs - u.newK[0, 2]) / u.focal, (ys - u.newK[1, 2]) / u.focal,
                     np.ones(xs.shape)], -1).reshape(-1, 1, 3)
    if fisheye:
        proj, _ = cv2.fisheye.projectPoints(rays, np.zeros(3), np.zeros(3), K, D)
    else:
        proj, _ = cv2.projectPoints(rays, np.zeros(3), np.zeros(3), K, D)
    proj = proj.reshape(xs.shape + (2,))
    assert np.allclose(u.map_x[ys, xs], proj[..., 0], atol=0.05)
    assert np.allclose(u.map_y[ys, xs], proj[..., 1], atol=0.05)


def test_calibration_files(tmp_path):
    j = tmp_path / "cam.json"
    j.write_text(json.dumps({"camera_matrix": K.tolist(), "dist_coeffs": [-0.1, 0.01, 0, 0, 0],
                             "image_size": [W * 2, H * 2]}))
    u = Undistorter.from_file(str(j), W, H)
    y = tmp_path / "cam.yaml"
    fs = cv2.FileStorage(str(y), cv2.FILE_STORAGE_WRITE)
    fs.write("camera_matrix", K)
    fs.write("distortion_coefficients", np.array([-0.1, 0.01, 0, 0, 0]))
    fs.release()
    u2 = Undistorter.from_file(str(y), W, H)
    assert u.focal < u2.focal  # the JSON calibration was for a frame twice as big
    with pytest.raises(CLIError, match="no such file"):
        Undistorter.from_file(str(tmp_path / "none.json"), W, H)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"K": K.tolist()}))
    with pytest.raises(CLIError, match="distortion"):
        Undistorter.from_file(str(bad), W, H)


def test_cli_undistort_supplies_the_focal(tmp_path, capsys):
    clip = tone_clip(str(tmp_path / "in.mp4"), 3, width=W, height=H)
    cal = tmp_path / "cam.json"
    cal.write_text(json.dumps({"K": K.tolist(), "D": [-0.2, 0.05, 0, 0], "model": "fisheye"}))
    out = str(tmp_path / "o.mp4")
    assert main(["correct", clip, out, "--undistort", str(cal), "--method", "stereographic",
                 "--x264-preset", "ultrafast"]) == 0
    err = capsys.readouterr().err
    assert "undistortion camera matrix" in err
    assert V.probe(out).frame_count == 3
