"""The pieces of a split video joined into its output: their packets copied in order (no
re-encoding) with the source's audio; pieces whose codec headers differ are re-encoded
instead. The output appears only when complete (a partial file renamed onto it)."""

from __future__ import annotations

import os

__all__ = ["join_pieces"]

_SKIP_TAGS = ("major_brand", "minor_version", "compatible_brands", "encoder")


def _remove(path: str) -> None:
    try:
        os.remove(path)
    except OSError:
        pass


def join_pieces(pieces: list[str], source: str, output: str, *, copy_audio: bool = True,
                crf: int = 18, preset: str = "medium") -> int:
    """Write `output` from the pieces (in order) and the source's audio; returns the frames
    written. The pieces are removed once the output is complete."""
    import av

    from .. import video as V
    from ..video._outputs import commit_partial

    ins = [av.open(p) for p in pieces]
    try:
        heads = [bytes(c.streams.video[0].codec_context.extradata or b"") for c in ins]
        same = all(h == heads[0] for h in heads)
        if same:
            tmp = V.partial_path(output)
            try:
                n = _remux(ins, pieces[0], source if copy_audio else None, tmp)
                commit_partial(tmp, output)
            except BaseException:
                _remove(tmp)
                raise
    finally:
        for c in ins:
            c.close()
    if not same:
        n = _transcode(pieces, source, output, copy_audio, crf, preset)
    for p in pieces:
        _remove(p)
    return n


def _remux(ins, first: str, audio_from: str | None, tmp: str) -> int:
    import av

    from .. import video as V
    from ..video._audio import AudioCopy

    out = av.open(tmp, "w")
    audio = None
    try:
        vout = out.add_stream_from_template(ins[0].streams.video[0])
        for k, v in ins[0].metadata.items():
            if k not in _SKIP_TAGS:
                out.metadata[k] = v
        rot = V.probe(first).rotation
        if rot and hasattr(vout, "set_display_rotation"):
            vout.set_display_rotation(rot)
        if audio_from is not None:
            audio = AudioCopy.open(audio_from, out, tmp)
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
                if audio is not None and ts is not None:
                    audio.mux_until(float(ts * s.time_base) + 0.5)
        if audio is not None:
            audio.mux_until(None)
    finally:
        if audio is not None:
            audio.close()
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
            for fr in V.VideoReader(p, upright=True).frames():
                wr.write(fr.image, fr.pts)
                n += 1
    return n
