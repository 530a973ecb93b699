"""`correct_video` and `correct_image`: a whole clip (or one photo) through a `Corrector`."""

from __future__ import annotations

import contextlib
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from jaxtyping import Bool, Float, UInt8

from ._checks import (check_count, check_focals, check_frames, check_lines, check_mask,
                      check_overrides, check_focal)
from ._config import Config
from .energy import validate_boxes
from .pipeline import Corrector, FrameInput, Observer, similarity_arrays

__all__ = ["CorrectionResult", "correct_video", "correct_image", "check_frames", "check_focal"]


@dataclass
class CorrectionResult:
    """What `correct_video` returns.

    Attributes:
        frames: (N, H, W, 3) uint8 RGB, the corrected video, the same size as the input.
        meshes: (N, rows, cols, 2) float, the output position (x, y) of every vertex of `grid`.
        grid: (rows, cols, 2), the uniform source grid: vertex (r, c) at
            (c W/(cols-1), r H/(rows-1)).
        converged: whether every solve met its tolerance (a warning is raised when not).
        error_px: (N,) the estimated largest vertex error of the solve behind each frame.
        similarity: track_id -> (N, 4) the face's (a, b, t_x, t_y) (Eq. face_affine), NaN where
            the face is absent.
        faces, lines: the per-frame faces and line segments used (given or detected).
        config: the resolved `Config`.
    """

    frames: UInt8[np.ndarray, "N H W 3"]
    meshes: Float[np.ndarray, "N R C 2"]
    grid: Float[np.ndarray, "R C 2"]
    converged: bool
    error_px: Float[np.ndarray, " N"]
    similarity: dict[int, Float[np.ndarray, "N 4"]]
    faces: list[list[tuple[int, float, float, float, float]]]
    lines: list[Float[np.ndarray, "L 4"]]
    config: Config

    @property
    def image(self) -> UInt8[np.ndarray, "H W 3"]:
        """The first (for `correct_image`: the only) corrected frame."""
        return self.frames[0]


def correct_video(frames: UInt8[np.ndarray, "N H W 3"], focal, *, faces=None,
                  masks: Bool[np.ndarray, "N H W"] | None = None, lines=None, mode: str = "full",
                  past: int = 8, lookahead: int = 8, preset: str = "default", stride: int = 1,
                  strength: float = 1.0, observers: Sequence[Observer] = (),
                  staged: bool = True, **overrides) -> CorrectionResult:
    """Correct the face distortion of a wide-angle video.

    Args:
        frames: (N, H, W, 3) uint8 RGB, or a sequence of such frames.
        focal: focal length in px of the perspective input: one float, or N floats (zoom).
        faces: None (detect and track) or N lists of `(track_id, x0, y0, x1, y1)` boxes; track
            ids are integers, unique within a frame.
        masks: None (segment) or (N, H, W) bool subject masks.
        lines: None (detect and track) or N float arrays (L, 4) of segments `x0, y0, x1, y1`.
        mode: "full", "window", "sequential" or "per_frame" (see `jaxwarp.solve`).
        past, lookahead: the window's P and K (sequential uses K only).
        stride: window and sequential modes: frames emitted per solve (1 to lookahead + 1). S > 1
            is about S times faster; frame n + j of a run sees lookahead - j frames ahead.
        preset: "default" or "paper"; `overrides` set single `Config` fields (weights, rows, cols).
        strength: 0 (no correction) to 1 (full).
        observers: `jaxwarp.Observer`s of the `Corrector` (a `jaxwarp.Progress` bar, the
            `jaxwarp.debug.DebugWriter`).
        staged: perceive the next frames in a thread while the solve and the rendering run
            (`Corrector.run`); False runs every stage on this thread. The result is the same.

    Every argument is checked before any work starts. This is a loop over a `Corrector`.
    """
    frames = check_frames(frames)
    n, H, W = frames.shape[:3]
    focals = check_focals(focal, n)
    corrector = Corrector(preset, mode=mode, past=past, lookahead=lookahead, stride=stride,
                          strength=strength, observers=observers, n_frames=n,
                          **check_overrides(overrides))
    faces = check_count("faces", faces, n)
    lines = check_count("lines", lines, n)
    if faces is not None:
        faces = [validate_boxes(f, H, W, where=f" in frame {i}") for i, f in enumerate(faces)]
    if masks is not None:
        masks = check_count("masks", masks, n)
        masks = [check_mask(masks[i], H, W, name=f"masks[{i}]") for i in range(n)]
    if lines is not None:
        lines = [check_lines(seg, where=f" in frame {i}") for i, seg in enumerate(lines)]
    inputs = (FrameInput(frames[i], focals[i], None if faces is None else faces[i],
                         None if masks is None else masks[i], None if lines is None else lines[i])
              for i in range(n))
    with contextlib.closing(corrector.run(inputs, staged=staged)) as run:
        records = list(run)
    infos = [r.info for r in records]
    return CorrectionResult(
        frames=np.stack([r.frame for r in records]), meshes=np.stack([r.mesh for r in records]),
        grid=corrector.grid, converged=corrector.stats.converged,
        error_px=np.array([i.error_px for i in infos]), similarity=similarity_arrays(infos, n),
        faces=[i.faces for i in infos], lines=[i.lines for i in infos], config=corrector.config,
    )


def correct_image(image: UInt8[np.ndarray, "H W 3"], focal: float, faces=None,
                  masks: Bool[np.ndarray, "H W"] | None = None, lines=None,
                  preset: str = "default", **overrides) -> CorrectionResult:
    """The single-photo form of `correct_video` (mode "full"): `result.image` is the photo."""
    image = np.asarray(image)
    if image.ndim != 3 or image.shape[-1] != 3:
        raise ValueError(f"image must be (H, W, 3) RGB, got shape {image.shape}")
    if np.ndim(focal) != 0:
        raise ValueError("focal of a single image must be one float")
    if masks is not None:
        masks = np.asarray(masks)[None]
    return correct_video(
        image[None], check_focal(focal), faces=None if faces is None else [faces], masks=masks,
        lines=None if lines is None else [lines], mode="full", preset=preset, **overrides,
    )
