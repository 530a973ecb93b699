"""Audio copy: the packets of a file's first audio stream, muxed untouched into an output
(no re-encoding), interleaved with the video as it is written."""

from __future__ import annotations

import os

from ._common import VideoError, _av, _one_line

__all__ = ["AudioCopy"]


class AudioCopy:
    """Copies the first audio stream of `src` into the open output container `out`.

    `open` returns None when `src` has no audio. `mux_until(t)` muxes the packets whose
    timestamp is before `t` seconds; `mux_until(None)` the rest. `close()` closes the source.
    """

    def __init__(self, ain, stream, out_stream, out):
        self._ain = ain
        self._out = out
        self._stream = out_stream
        self._tb = stream.time_base
        self._packets = (p for p in ain.demux(stream) if p.size)
        self._pending = None

    @classmethod
    def open(cls, src: str, out, out_path: str) -> "AudioCopy | None":
        av = _av()
        try:
            ain = av.open(src, "r")
        except Exception as exc:
            raise VideoError(f"cannot read audio from {src}: {_one_line(exc)}") from exc
        if not ain.streams.audio:
            ain.close()
            return None
        a = ain.streams.audio[0]
        try:
            aout = out.add_stream_from_template(a)
        except Exception as exc:
            ain.close()
            raise VideoError(f"cannot copy the {a.codec_context.name} audio into "
                             f"{os.path.splitext(out_path)[1] or 'this'} container: "
                             f"{_one_line(exc)}") from exc
        return cls(ain, a, aout, out)

    def mux_until(self, seconds: float | None) -> None:
        """Mux audio packets whose dts is before `seconds` (all of them when None)."""
        if self._packets is None:
            return
        while True:
            p = self._pending
            if p is None:
                try:
                    p = next(self._packets)
                except StopIteration:
                    self._packets = None
                    return
            t = p.dts if p.dts is not None else p.pts
            if seconds is not None and t is not None and float(t * self._tb) > seconds:
                self._pending = p
                return
            self._pending = None
            p.stream = self._stream
            self._out.mux(p)

    def close(self) -> None:
        self._packets = None
        self._pending = None
        if self._ain is not None:
            try:
                self._ain.close()
            finally:
                self._ain = None
