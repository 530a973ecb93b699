"""Image sequences: the frames of a folder of images, a glob or a printf pattern, in order."""

from __future__ import annotations

import glob
import os
import re
from typing import Iterator

import numpy as np

from ._common import VideoError
from ._images import is_image_path, read_image

__all__ = ["ImageSequence", "is_image_sequence"]


class ImageSequence:
    """Frames from a folder of images, a glob pattern (`frames/*.png`) or a printf pattern
    (`frames/%04d.png`), in sorted (natural) order."""

    def __init__(self, spec: str):
        self.spec = os.fspath(spec)
        if os.path.isdir(self.spec):
            paths = [os.path.join(self.spec, n) for n in os.listdir(self.spec)
                     if is_image_path(n) and not n.startswith(".")]
        elif re.search(r"%0?\d*d", self.spec):
            d, base = os.path.split(self.spec)
            head, tail = re.split(r"%0?\d*d", base, maxsplit=1)
            rx = re.compile(re.escape(head) + r"\d+" + re.escape(tail) + "$")
            folder = d or "."
            names = os.listdir(folder) if os.path.isdir(folder) else []
            paths = [os.path.join(d, n) for n in names if rx.match(n)]
        else:
            paths = glob.glob(self.spec)
        paths = [p for p in paths if is_image_path(p)]
        if not paths:
            raise VideoError(f"cannot read {self.spec}: no images found")
        self.paths = sorted(paths, key=_natural_key)
        first = read_image(self.paths[0])
        self.height, self.width = first.shape[:2]

    def __len__(self) -> int:
        return len(self.paths)

    def __iter__(self) -> Iterator[np.ndarray]:
        for p in self.paths:
            img = read_image(p)
            if img.shape[:2] != (self.height, self.width):
                raise VideoError(f"{p} is {img.shape[1]}x{img.shape[0]}, the sequence is "
                                 f"{self.width}x{self.height}")
            yield img


def _natural_key(s: str) -> list:
    return [int(t) if t.isdigit() else t.lower() for t in re.split(r"(\d+)", s)]


def is_image_sequence(spec: str) -> bool:
    s = os.fspath(spec)
    return os.path.isdir(s) or any(ch in s for ch in "*?[") or bool(re.search(r"%0?\d*d", s))
