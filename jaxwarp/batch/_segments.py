"""Long videos split into segments across workers, and joined again.

Segment k emits frames [a_k, b_k). Its worker decodes and solves frames [a_k - W, b_k + M): W
frames of warm-up before it and M of margin after it, overlapping its neighbours. Inside a worker
the solve is `full_segments`' chain of blocks, each holding the frame before it at the mesh it
emitted for it. Segment boundaries and the warm-up are multiples of the block's emitted length
(`FULL_SEGMENT`) so that, from the first block after the warm-up on, a worker solves exactly the
blocks a single worker would, with the held frame at its own estimate of the single worker's
mesh. The estimate's error is what the warm-up's first (free) block differs by, shrunk by the
decay of the energy's coupling over W frames: a longer W makes the joined meshes converge to the
single-worker meshes (`bench.batch --segments` measures it). The margin M is the lookahead the
single worker gives the last emitted block (`FULL_MARGIN`; the streaming modes' lookahead).

Two things keep the joined meshes from being the single worker's:
- the solve: the warm-up's free start decays slowly on the default mesh (lambda_t 128; with the
  same perception the difference halves about every 64 frames of warm-up, 0.22 px at W = 64 and
  0.10 px at W = 128 on a 320x240 clip). To be exact rather than convergent in W, the split
  needs from the solver a block whose frames before *and after* it are held at given meshes
  (today only the frame before can be held), so that the workers can iterate block sweeps (each
  solving its segment with its neighbours' current boundary frames held, in parallel) until the
  boundary frames stop moving: that converges to the joint solve of the whole video;
- perception: a worker starting at a_k - W has seen fewer frames than a single worker at a_k.
  Faces agree within a few frames (the detector runs every 8), but the line tracker keeps the
  lines it has ever tracked (79 a frame at the start of that clip, 215 after 300 frames), so a
  restarted tracker holds different lines however long the warm-up, and the meshes differ by
  0.5-0.9 px there. The split needs perception whose state forgets (a line not seen again for D
  frames is dropped); then a warm-up longer than D makes perception identical.

The pieces each worker encodes (no audio, the source's timestamps) are joined by copying their
packets into one file with the source's audio (no re-encoding); pieces whose codec headers differ
are re-encoded instead.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

__all__ = ["Segment", "plan_segments", "join_pieces", "join_meshes", "align_for"]


@dataclass(frozen=True)
class Segment:
    """Frames [emit) written, [decode) decoded and solved."""

    index: int
    decode: tuple[int, int]
    emit: tuple[int, int]


def align_for(options: dict) -> tuple[int, int]:
    """(alignment, margin) of segment boundaries for the settings: full mode's block length and
    lookahead, the streaming modes' stride and lookahead."""
    from ..solve import FULL_MARGIN, FULL_SEGMENT

    mode = options.get("mode", "full")
    if options.get("method", "ours") in ("shih", "shih-fir"):
        return 1, len(options.get("fir_taps") or ()) or 8
    if mode == "full":
        return FULL_SEGMENT, FULL_MARGIN
    if mode in ("window", "sequential"):
        return int(options.get("stride") or 1), int(options.get("lookahead") or 0)
    return 1, 0


def plan_segments(n: int, length: int, warmup: int, align: int, margin: int) -> list[Segment]:
    """Split n frames into segments of about `length` emitted frames (rounded up to `align`),
    each decoded with `warmup` frames before (rounded up to `align`) and `margin` after.

    A video not longer than 1.5 segments is one segment; a short last piece joins the one before.
    """
    if length <= 0:
        raise ValueError(f"segment length must be > 0, got {length}")
    align = max(1, int(align))
    length = -(-int(length) // align) * align
    warmup = -(-max(0, int(warmup)) // align) * align
    if n <= length * 3 // 2:
        return [Segment(0, (0, n), (0, n))]
    starts = list(range(0, n, length))
    if n - starts[-1] < length // 2:
        starts.pop()
    out = []
    for k, a in enumerate(starts):
        b = starts[k + 1] if k + 1 < len(starts) else n
        out.append(Segment(k, (max(0, a - warmup), min(n, b + margin)), (a, b)))
    return out


def join_meshes(parts: list[str], path: str) -> str:
    """Concatenate the segments' mesh files into one .npy (atomically) and remove the parts."""
    from ._worker import _save_meshes

    arrays = [np.load(p) for p in parts]
    _save_meshes(path, list(np.concatenate(arrays)))
    for p in parts:
        _remove(p)
    return path


def _remove(path: str) -> None:
    try:
        os.remove(path)
    except OSError:
        pass


def join_pieces(pieces: list[str], source: str, output: str, *, copy_audio: bool = True,
                crf: int = 18, preset: str = "medium") -> int:
    """Write `output` from the segments' pieces (in order) plus the source's audio; returns the
    frames written. The pieces are removed. The output appears only when complete."""
    from .. import video as V

    av = V._av()
    ins = [av.open(p) for p in pieces]
    try:
        heads = [bytes(c.streams.video[0].codec_context.extradata or b"") for c in ins]
        if any(h != heads[0] for h in heads):
            return _transcode(pieces, source, output, copy_audio, crf, preset)
        tmp = V.partial_path(output)
        try:
            n = _remux(av, ins, source, tmp, copy_audio)
            os.replace(tmp, output)
        except BaseException:
            _remove(tmp)
            raise
    finally:
        for c in ins:
            c.close()
    for p in pieces:
        _remove(p)
    return n


def _remux(av, ins, source: str, tmp: str, copy_audio: bool) -> int:
    out = av.open(tmp, "w")
    try:
        v0 = ins[0].streams.video[0]
        vout = out.add_stream_from_template(v0)
        for k, v in ins[0].metadata.items():
            if k not in ("major_brand", "minor_version", "compatible_brands", "encoder"):
                out.metadata[k] = v
        rot = 0
        from .. import video as V

        info = V.probe(ins[0].name)
        rot = info.rotation
        if rot and hasattr(vout, "set_display_rotation"):
            vout.set_display_rotation(rot)
        ain = aout = apkts = None
        if copy_audio:
            ain = av.open(source)
            if ain.streams.audio:
                a = ain.streams.audio[0]
                aout = out.add_stream_from_template(a)
                apkts = (p for p in ain.demux(a) if p.size)
        pending = None

        def audio_until(t):
            nonlocal pending, apkts
            while apkts is not None:
                p = pending
                if p is None:
                    p = next(apkts, None)
                    if p is None:
                        apkts = None
                        return
                ts = p.dts if p.dts is not None else p.pts
                if t is not None and ts is not None and float(ts * p.time_base) > t:
                    pending = p
                    return
                pending = None
                p.stream = aout
                out.mux(p)

        n = 0
        for c in ins:
            s = c.streams.video[0]
            for p in c.demux(s):
                if not p.size:
                    continue
                ts = p.dts if p.dts is not None else p.pts
                p.stream = vout
                out.mux(p)
                n += 1
                if ts is not None:
                    audio_until(float(ts * s.time_base) + 0.5)
        audio_until(None)
        if ain is not None:
            ain.close()
    finally:
        out.close()
    return n


def _transcode(pieces, source, output, copy_audio, crf, preset) -> int:
    """The fallback join: decode the pieces and encode one output."""
    from .. import video as V

    info = V.probe(source)
    w, h = info.display_size
    n = 0
    with V.VideoWriter(output, w, h, source=info, upright=True, copy_audio=copy_audio,
                       crf=crf, preset=preset) as wr:
        for p in pieces:
            r = V.VideoReader(p, upright=True)
            for fr in r.frames():
                wr.write(fr.image, fr.pts)
                n += 1
    for p in pieces:
        _remove(p)
    return n
