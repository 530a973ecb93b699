"""A batch worker's staged loop fits its share of the cores: OpenCV and onnxruntime get half
of it beside the solve (as `jaxwarp correct` gives them half the machine's), and the worker
hands that count to `correct_one`, the loop `jaxwarp correct` runs."""

import cv2
import pytest

from batch_clips import SMALL, face_clip
from jaxwarp import _stages
from jaxwarp.batch import Task, Worker
from jaxwarp.batch._command import BATCH_KEYS
from jaxwarp.cli import _correct, build_parser
from jaxwarp.perception import _models


@pytest.fixture
def restore_threads():
    limit, cap, cv = list(_stages._LIMIT), list(_models._CAP), cv2.getNumThreads()
    yield
    _stages._LIMIT[:], _models._CAP[:] = limit, cap
    cv2.setNumThreads(cv)


def test_a_worker_gives_its_staged_loop_half_its_share_of_the_cores(restore_threads, tmp_path,
                                                                    monkeypatch):
    seen = []

    def fake_run(corrector, src, sink, und, focal_at, inp, *, staged=True, threads=None):
        seen.append(threads)
        raise ValueError("stopped by the test")

    monkeypatch.setattr(_correct, "_run", fake_run)
    w = Worker("test", "inline", cores=2)
    assert w.threads == 1 and _models.num_threads() == 1 and cv2.getNumThreads() == 1
    assert Worker("test", "inline", cores=4).threads == 2
    clip = face_clip(tmp_path / "a.mp4", frames=4)
    a = build_parser().parse_args(["batch", clip, "--out-dir", str(tmp_path), *SMALL])
    options = {k: v for k, v in vars(a).items() if k not in BATCH_KEYS}
    options["set"] = dict(options["set"])
    res = w.run(Task("video", "a.mp4", clip, str(tmp_path / "out" / "a.mp4"), options))
    assert seen == [1] and res.status == "failed" and "stopped by the test" in res.error
    assert not (tmp_path / "out" / "a.mp4").exists()
