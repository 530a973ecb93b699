"""Lens undistortion before the correction (the paper assumes perspective input): OpenCV's
pinhole and fisheye models, from a calibration file."""

from __future__ import annotations

import json
import os

import numpy as np

from ._common import CLIError

__all__ = ["Undistorter", "make_undistorter"]


class Undistorter:
    """Remove lens distortion with OpenCV before the correction (the paper assumes perspective
    input). The new perspective camera has its principal point at the frame centre (jaxwarp's
    optical centre) and focal `focal` px, which then is the focal of the correction."""

    def __init__(self, K: np.ndarray, D: np.ndarray, width: int, height: int, *,
                 fisheye: bool = False, balance: float = 0.0, calib_size=None):
        import cv2

        K = np.asarray(K, dtype=np.float64).reshape(3, 3).copy()
        D = np.asarray(D, dtype=np.float64).reshape(-1)
        if calib_size is not None and tuple(calib_size) != (width, height):
            sx, sy = width / calib_size[0], height / calib_size[1]
            K[0, :] *= sx
            K[1, :] *= sy
        size = (int(width), int(height))
        if fisheye:
            if D.size != 4:
                raise CLIError(f"the fisheye model needs 4 distortion coefficients, got {D.size}")
            newK = cv2.fisheye.estimateNewCameraMatrixForUndistortRectify(
                K, D.reshape(4, 1), size, np.eye(3), balance=float(balance))
        else:
            if D.size not in (4, 5, 8, 12, 14):
                raise CLIError(f"OpenCV distortion needs 4, 5, 8, 12 or 14 coefficients, got "
                               f"{D.size}")
            newK, _ = cv2.getOptimalNewCameraMatrix(K, D, size, float(balance), size)
        f = 0.5 * (newK[0, 0] + newK[1, 1])
        newK = np.array([[f, 0, 0.5 * width - 0.5], [0, f, 0.5 * height - 0.5], [0, 0, 1.0]])
        if fisheye:
            mx, my = cv2.fisheye.initUndistortRectifyMap(K, D.reshape(4, 1), np.eye(3), newK, size,
                                                         cv2.CV_32FC1)
        else:
            mx, my = cv2.initUndistortRectifyMap(K, D, None, newK, size, cv2.CV_32FC1)
        self.map_x, self.map_y = mx, my
        self.focal = float(f)
        self.newK = newK

    @classmethod
    def from_file(cls, path: str, width: int, height: int, *, fisheye: bool | None = None,
                  balance: float = 0.0) -> "Undistorter":
        """Read camera matrix and distortion from JSON ({"camera_matrix" | "K": 3x3,
        "dist_coeffs" | "D": [...], "model": "fisheye"|"pinhole", "image_size": [w, h]}) or an
        OpenCV FileStorage YAML/XML (camera_matrix, distortion_coefficients)."""
        import cv2

        if not os.path.isfile(path):
            raise CLIError(f"cannot read calibration {path}: no such file")
        K = D = None
        model = None
        size = None
        if path.lower().endswith(".json"):
            try:
                with open(path) as fh:
                    d = json.load(fh)
            except (OSError, ValueError) as exc:
                raise CLIError(f"cannot read calibration {path}: {exc}") from exc
            K = d.get("camera_matrix", d.get("K"))
            D = d.get("dist_coeffs", d.get("distortion_coefficients", d.get("D")))
            model = d.get("model")
            size = d.get("image_size")
        else:
            fs = cv2.FileStorage(path, cv2.FILE_STORAGE_READ)
            if not fs.isOpened():
                raise CLIError(f"cannot read calibration {path}: not an OpenCV YAML/XML/JSON file")
            for name in ("camera_matrix", "K", "cameraMatrix"):
                n = fs.getNode(name)
                if not n.empty():
                    K = n.mat()
                    break
            for name in ("distortion_coefficients", "dist_coeffs", "D", "distCoeffs"):
                n = fs.getNode(name)
                if not n.empty():
                    D = n.mat()
                    break
            n = fs.getNode("model")
            if not n.empty():
                model = n.string()
            w, h = fs.getNode("image_width"), fs.getNode("image_height")
            if not w.empty() and not h.empty():
                size = (int(w.real()), int(h.real()))
            fs.release()
        if K is None or D is None:
            raise CLIError(f"calibration {path} needs a camera matrix and distortion coefficients")
        try:
            K = np.asarray(K, dtype=np.float64).reshape(3, 3)
            D = np.asarray(D, dtype=np.float64).reshape(-1)
        except ValueError as exc:
            raise CLIError(f"calibration {path}: camera matrix must be 3x3") from exc
        fe = fisheye if fisheye is not None else (str(model or "").lower() == "fisheye")
        return cls(K, D, width, height, fisheye=fe, balance=balance, calib_size=size)

    def __call__(self, frame: np.ndarray) -> np.ndarray:
        import cv2

        return cv2.remap(frame, self.map_x, self.map_y, cv2.INTER_LINEAR,
                         borderMode=cv2.BORDER_CONSTANT)


def make_undistorter(args, width: int, height: int) -> Undistorter | None:
    """The undistortion that --undistort asks for, or None."""
    if not args.undistort:
        return None
    return Undistorter.from_file(args.undistort, width, height,
                                 fisheye=True if args.fisheye else None,
                                 balance=args.undistort_balance)
