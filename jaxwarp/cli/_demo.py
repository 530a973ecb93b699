"""`jaxwarp demo`: the built-in synthetic wide-angle clip, corrected, with the paper's comparisons.

Faces, masks and lines come from the scene (no detector runs); the correction is
`jaxwarp.correct_video`, a loop over the `Corrector`.
"""

from __future__ import annotations

import os

import numpy as np

from .. import baselines as B
from .. import video as V
from ..projection import fov_from_focal
from ._common import CLIError, say
from ._signals import Checkpoints

__all__ = ["cmd_demo", "comparison_grid"]


def cmd_demo(args) -> int:
    """Render the clip, correct it and write input, output and side-by-side videos, a
    before/after PNG, the comparison grid, the similarity plot and an overlay."""
    from .. import synthetic
    from .._api import correct_video
    from ..debug import (SBS_GAP, _write_png, comparison_pair, overlay_panel, plot_similarity,
                         side_by_side)
    from ..testing import tone_clip

    if args.frames is not None and args.frames < 1:
        raise CLIError(f"--frames must be >= 1, got {args.frames}")
    os.makedirs(args.out_dir, exist_ok=True)
    kw = {} if args.frames is None else {"n_frames": args.frames}
    w, h = args.size
    scene = synthetic.make_scene(w, h, **kw)
    frames, focal = np.asarray(scene.frames), scene.focal
    n = frames.shape[0]
    f_mid = float(np.mean(focal))
    say(args, f"synthetic clip: {n} frames {w}x{h}, focal {f_mid:.1f} px (diagonal FOV "
              f"{fov_from_focal(f_mid, h, w):.0f} deg)")
    fps = float(getattr(scene, "fps", 24) or 24)
    p_in, p_out, p_sbs = (os.path.join(args.out_dir, f) for f in
                          ("input.mp4", "output.mp4", "side_by_side.mp4"))
    tone_clip(p_in, iter(frames), width=w, height=h, fps=fps, crf=16)
    say(args, f"correcting (mode {args.mode}, strength {args.strength:g})")
    try:
        res = correct_video(frames, focal, faces=scene.faces, masks=scene.masks,
                            lines=scene.lines, mode=args.mode, strength=args.strength,
                            preset=args.preset, observers=[Checkpoints()], **(args.set or {}))
    except (TypeError, ValueError) as exc:
        raise CLIError(str(exc)) from exc
    info = V.probe(p_in)
    with V.VideoWriter(p_out, w, h, source=info, crf=16) as wr:
        for f in res.frames:
            wr.write(f)
    with V.VideoWriter(p_sbs, 2 * w + SBS_GAP, h, source=info, crf=16) as wr:
        for a, b in zip(frames, res.frames):
            wr.write(comparison_pair(a, b))
    k = _still_index(scene.faces, n)
    written = [p_in, p_out, p_sbs]
    p_png = os.path.join(args.out_dir, "before_after.png")
    _write_png(p_png, side_by_side(frames[k], res.frames[k], gap=8,
                                   labels=("input (perspective)", "jaxwarp")))
    p_cmp = os.path.join(args.out_dir, "comparisons.png")
    _write_png(p_cmp, comparison_grid(frames[k], res.frames[k], float(np.atleast_1d(focal)[
        min(k, np.size(focal) - 1)])))
    written += [p_png, p_cmp]
    if res.similarity:
        written.append(plot_similarity(res.similarity,
                                       os.path.join(args.out_dir, "similarity.png"), fps=fps))
    p_ov = os.path.join(args.out_dir, "overlay.png")
    _write_png(p_ov, overlay_panel(frames[k], res.frames[k], res.meshes[k], faces=res.faces[k],
                                   mask=scene.masks[k], lines=res.lines[k], index=k))
    written.append(p_ov)
    for p in written:
        print(p)
    return 0


def comparison_grid(frame: np.ndarray, ours: np.ndarray | None, focal: float, *,
                    fit: str = "crop", pannini_d: float = 1.0,
                    zorin_barr_lambda: float = 0.5) -> np.ndarray:
    """The paper's comparison figure for one frame: input (perspective), stereographic, Pannini,
    Mercator, Zorin-Barr and ours (when given), labelled, in a 2 x 3 grid."""
    from ..debug import label

    h, w = frame.shape[:2]
    tiles = [("input (perspective)", frame)]
    for m, name in (("stereographic", "stereographic"), ("pannini", f"Pannini d={pannini_d:g}"),
                    ("mercator", "Mercator"),
                    ("zorin-barr", f"Zorin-Barr lambda={zorin_barr_lambda:g}")):
        gw = B.GlobalWarp(m, h, w, fit=fit, pannini_d=pannini_d,
                          zorin_barr_lambda=zorin_barr_lambda)
        tiles.append((name, gw(frame, focal)))
    if ours is not None:
        tiles.append(("ours", ours))
    cols = 3
    rows = (len(tiles) + cols - 1) // cols
    gap = 6
    out = np.full((rows * h + (rows - 1) * gap, cols * w + (cols - 1) * gap, 3), 255, np.uint8)
    for i, (name, img) in enumerate(tiles):
        r, c = divmod(i, cols)
        y, x = r * (h + gap), c * (w + gap)
        out[y:y + h, x:x + w] = img
        label(out, name, (x + 6, y + 6), span=(x, x + w))
    return out


def _still_index(faces, n: int) -> int:
    """A frame with the most faces, near the middle."""
    counts = [len(f or ()) for f in faces]
    best = max(counts) if counts else 0
    cands = [i for i, c in enumerate(counts) if c == best]
    return min(cands, key=lambda i: abs(i - n // 2)) if cands else n // 2
