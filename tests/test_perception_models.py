"""The shipped ONNX models: present, loaded once without network, clear errors when broken."""

import socket

import numpy as np
import pytest

from jaxwarp.perception import MODELS_DIR, ModelFileError, model_path, num_threads, session
from jaxwarp.perception._models import MODELS


@pytest.mark.parametrize("name", sorted(MODELS))
def test_model_file_ships_with_its_licence(name):
    path = model_path(name)
    assert path.stat().st_size > 100_000
    stem = "CENTERFACE" if name.startswith("centerface") else "SELFIE_SEGMENTATION"
    licence = (MODELS_DIR / f"{stem}_LICENSE.txt").read_text()
    assert ("MIT License" in licence) if stem == "CENTERFACE" else ("Apache License" in licence)
    assert name in (MODELS_DIR / "README.md").read_text()


def test_sessions_are_created_once_and_use_every_core(monkeypatch):
    import os

    from jaxwarp.perception import _models

    monkeypatch.setattr(_models, "_CAP", [])  # no cap left by a staged run earlier in the process
    a = session("selfie_segmentation.onnx")
    b = session("selfie_segmentation.onnx")
    assert a is b
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    assert num_threads() == cores
    assert a.get_session_options().intra_op_num_threads == num_threads()
    assert [i.name for i in a.get_inputs()] == ["input_1"]


def test_loading_needs_no_network(monkeypatch, tmp_path):
    def refuse(*args, **kwargs):
        raise AssertionError("model loading tried to open a network connection")

    monkeypatch.setattr(socket.socket, "connect", refuse)
    monkeypatch.setattr(socket, "create_connection", refuse)
    # A fresh copy in another folder forces a new session.
    (tmp_path / "selfie_segmentation_landscape.onnx").write_bytes(
        model_path("selfie_segmentation_landscape.onnx").read_bytes()
    )
    sess = session("selfie_segmentation_landscape.onnx", tmp_path)
    out = sess.run(None, {"input_1": np.zeros((1, 144, 256, 3), np.float32)})[0]
    assert out.shape == (1, 144, 256, 1)


def test_missing_model_names_the_file_and_the_rebuild_script(tmp_path):
    with pytest.raises(ModelFileError) as err:
        session("centerface.onnx", tmp_path)
    msg = str(err.value)
    assert "centerface.onnx" in msg and "missing" in msg
    assert "python tools/build_centerface.py" in msg


def test_corrupt_model_names_the_file_and_the_rebuild_script(tmp_path):
    (tmp_path / "selfie_segmentation.onnx").write_bytes(b"not an onnx file" * 100)
    with pytest.raises(ModelFileError) as err:
        session("selfie_segmentation.onnx", tmp_path)
    msg = str(err.value)
    assert "selfie_segmentation.onnx" in msg and "corrupt" in msg
    assert "python tools/build_selfie_segmentation.py" in msg


def test_wrong_graph_is_reported_as_corrupt(tmp_path):
    # A valid ONNX file with the wrong graph (the segmentation net saved as the detector).
    (tmp_path / "centerface.onnx").write_bytes(model_path("selfie_segmentation.onnx").read_bytes())
    with pytest.raises(ModelFileError, match="centerface.onnx"):
        session("centerface.onnx", tmp_path)
