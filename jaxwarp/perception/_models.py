"""The ONNX models shipped in ``jaxwarp/models``: paths, rebuild hints and cached sessions."""

from __future__ import annotations

import os
import threading
from pathlib import Path

__all__ = ["MODELS_DIR", "MODELS", "ModelFileError", "model_path", "session", "num_threads",
           "set_num_threads"]

MODELS_DIR = Path(__file__).resolve().parent.parent / "models"

# file name -> (the input name the graph must have, the command that rebuilds the file)
MODELS: dict[str, tuple[str, str]] = {
    "centerface.onnx": ("input.1", "python tools/build_centerface.py"),
    "selfie_segmentation.onnx": ("input_1", "python tools/build_selfie_segmentation.py"),
    "selfie_segmentation_landscape.onnx": ("input_1", "python tools/build_selfie_segmentation.py"),
}

_lock = threading.Lock()
_sessions: dict[tuple[str, int], object] = {}


class ModelFileError(RuntimeError):
    """A shipped model file is missing or cannot be loaded; the message says how to rebuild it."""


def _rebuild_hint(name: str) -> str:
    cmd = MODELS[name][1] if name in MODELS else "the matching tools/build_*.py script"
    return (
        f"rebuild it from the jaxwarp source tree with `pip install onnx tflite onnxruntime && {cmd}` "
        "(see jaxwarp/models/README.md), or reinstall jaxwarp"
    )


_CAP: list[int] = []


def set_num_threads(n: int | None) -> None:
    """Cap the threads of the sessions made from now on at `n` (None: no cap), e.g. so that
    perception running beside the solve does not ask for every core."""
    _CAP[:] = [] if n is None else [max(1, int(n))]


def num_threads() -> int:
    """Threads for onnxruntime: the cores this process may run on (at most `set_num_threads`)."""
    try:
        cores = max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        cores = max(1, os.cpu_count() or 1)
    return min([cores] + _CAP)


def model_path(name: str, models_dir: str | os.PathLike | None = None) -> Path:
    """The path of a shipped model; raises :class:`ModelFileError` if the file is missing."""
    path = Path(models_dir) / name if models_dir is not None else MODELS_DIR / name
    if not path.is_file():
        raise ModelFileError(f"model file {path} is missing; {_rebuild_hint(name)}")
    return path


def session(name: str, models_dir: str | os.PathLike | None = None):
    """An ``onnxruntime.InferenceSession`` for ``name``, created once per process and reused.

    No network is used: the file is read from the package. A file that onnxruntime cannot parse,
    or whose graph lacks the expected input, raises :class:`ModelFileError` naming the file.
    """
    path = model_path(name, models_dir)
    key = (str(path), num_threads())
    with _lock:
        sess = _sessions.get(key)
        if sess is not None:
            return sess
        import onnxruntime as ort  # noqa: PLC0415 - keep `import jaxwarp` light

        opts = ort.SessionOptions()
        opts.intra_op_num_threads = key[1]
        opts.inter_op_num_threads = 1
        opts.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
        opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
        opts.log_severity_level = 3
        # Spinning worker threads hold the cores between calls; with other work on the machine
        # (the solver, the renderer, other processes) that costs far more than it saves.
        opts.add_session_config_entry("session.intra_op.allow_spinning", "0")
        try:
            sess = ort.InferenceSession(str(path), sess_options=opts, providers=["CPUExecutionProvider"])
        except Exception as exc:  # onnxruntime raises several types for bad files
            raise ModelFileError(f"model file {path} is corrupt or unreadable ({exc}); {_rebuild_hint(name)}") from exc
        expected = MODELS.get(name, (None, ""))[0]
        if expected is not None and [i.name for i in sess.get_inputs()] != [expected]:
            raise ModelFileError(
                f"model file {path} has inputs {[i.name for i in sess.get_inputs()]}, expected [{expected!r}]; "
                f"{_rebuild_hint(name)}"
            )
        _sessions[key] = sess
        return sess
