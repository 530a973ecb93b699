"""The Corrector's face back-fill: full mode follows a late track back (push, run staged and
not), every frame comes out once with its meta, the streaming modes do not delay, and a bad
`backfill` is an error."""

import numpy as np
import pytest

import jaxwarp
from jaxwarp.perception import FaceDetector, FaceTracker, Perception
from jaxwarp.testing import FaceMotion, astronaut_face, render_clip

N = 20
FOUND = 16  # the scripted detector reports the face from this key frame on
MESH = dict(rows=7, cols=9)


class Scripted(FaceDetector):
    """Reports the true box from frame FOUND on; counts the frames from its box list."""

    def __init__(self, boxes):
        super().__init__()
        self.boxes, self.calls = boxes, 0

    def detect(self, frame):
        # the tracker detects on frames 0, 8, 16 (its key frames): which one this is
        k = 8 * self.calls
        self.calls += 1
        if k < FOUND:
            return np.zeros((0, 5), np.float32)
        return np.array([[*self.boxes[k], 0.9]], np.float32)


@pytest.fixture(scope="module")
def clip():
    motion = FaceMotion(astronaut_face(), (0.30, 0.45), (0.70, 0.50), 0.25)
    frames, truth = render_clip(240, 320, [motion], N, pan=(0.3, 0.1))
    return frames, [b[0] for b in truth.boxes]


def corrector(clip, **kw):
    _, boxes = clip
    tracker = FaceTracker(detector=Scripted(boxes), recheck_every=100)
    return jaxwarp.Corrector(perception=Perception(face_tracker=tracker), **MESH, **kw)


def faces_out(records):
    return [[f[0] for f in r.info.faces] for r in records]


@pytest.mark.parametrize("how", ["push", "run", "run-staged"])
def test_full_mode_corrects_the_face_before_it_is_found(clip, how):
    frames, _ = clip
    c = corrector(clip)
    if how == "push":
        pushed = [c.push(f, 300.0, meta=i) for i, f in enumerate(frames)]
        assert pushed == [[]] * N
        out = list(c.finish())
    else:
        out = list(c.run(((f, 300.0) for f in frames), staged=how == "run-staged"))
    assert [r.index for r in out] == list(range(N))
    assert all(len(f) == 1 for f in faces_out(out))  # the face in every frame, one id
    assert len({i for ids in faces_out(out) for i in ids}) == 1
    if how == "push":
        assert [r.info.meta for r in out] == list(range(N))
    moved = [np.abs(r.mesh - c.grid).max() for r in out]
    assert min(moved[:FOUND]) > 0.1  # the early frames are corrected too


def test_without_backfill_the_early_frames_have_no_face(clip):
    frames, _ = clip
    out = list(corrector(clip, backfill=0).run((f, 300.0) for f in frames))
    assert [len(f) for f in faces_out(out)] == [0] * FOUND + [1] * (N - FOUND)


def test_the_streaming_modes_do_not_hold_frames_back(clip):
    frames, _ = clip
    c = corrector(clip, mode="sequential", lookahead=2)
    emitted = [len(c.push(f, 300.0)) for f in frames[:5]]
    assert emitted == [0, 0, 1, 1, 1]
    assert c._backfill_horizon(frames[0].shape) == 0


def test_full_mode_holds_at_most_256_mb_of_frames():
    c = jaxwarp.Corrector()
    assert c._backfill_horizon((480, 640, 3)) == 24
    assert c._backfill_horizon((2160, 3840, 3)) == 10
    assert jaxwarp.Corrector(backfill=40)._backfill_horizon((2160, 3840, 3)) == 40


@pytest.mark.parametrize("bad", [-1, 1.5, "24", True])
def test_a_bad_backfill_is_an_error(bad):
    with pytest.raises(ValueError, match="backfill"):
        jaxwarp.Corrector(backfill=bad)


def test_release_perceives_the_held_frames_without_solving(clip):
    frames, _ = clip

    class Seen(jaxwarp.Observer):
        def __init__(self):
            self.pushed_frames = []

        def pushed(self, index, frame, info, mask):
            self.pushed_frames.append((index, len(info.faces)))

    seen = Seen()
    c = corrector(clip, observers=[seen])
    for f in frames:
        c.push(f, 300.0)
    assert len(seen.pushed_frames) == N - 24 if N > 24 else seen.pushed_frames == []
    assert c.release() == []
    assert seen.pushed_frames == [(k, 1) for k in range(N)]
    assert c.stats.frames_in == N and c.stats.frames_out == 0
