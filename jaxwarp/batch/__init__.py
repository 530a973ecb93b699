"""Many videos: `jaxwarp batch`, on this machine (worker processes) or on a Ray cluster (actors).

One job model (`collect_jobs`: files, folders, globs, CSV manifests; outputs mirror the inputs),
one manifest (`Manifest`: content hash, settings and result per output, for resuming), one
scheduler (`run_batch`) over two pools with the same interface (`LocalPool`, `RayPool`), and one
worker (`Worker`) that keeps a `jaxwarp.Corrector` from video to video and runs each video
through the loop of `jaxwarp correct`. A long video can be split across workers (`_split`):
they perceive and render their segments in parallel around one joint solve.

Importing this package is light: the engines import JAX, the models and Ray when they start.
"""

from ._command import cmd_batch
from ._jobs import BatchError, Job, collect_jobs, content_hash, job_settings, settings_hash
from ._manifest import Decision, Manifest
from ._pool import Event, LocalPool, Pool
from ._report import COLUMNS, write_report
from ._run import BatchConfig, check_out_dir, run_batch
from ._split import Segment, join_records, match_tracks, plan_segments, relabel
from ._worker import Task, VideoResult, Worker


def __getattr__(name):  # Ray, the models and JAX are imported only when asked for
    if name == "RayPool":
        from ._ray import RayPool

        return RayPool
    if name in ("Tally", "face_displacement", "save_meshes"):
        from . import _tally

        return getattr(_tally, name)
    if name == "join_pieces":
        from ._join import join_pieces

        return join_pieces
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "cmd_batch", "BatchError", "Job", "collect_jobs", "content_hash", "job_settings",
    "settings_hash", "Decision", "Manifest", "Event", "Pool", "LocalPool", "RayPool", "COLUMNS",
    "write_report", "BatchConfig", "check_out_dir", "run_batch", "Segment", "plan_segments",
    "match_tracks", "relabel", "join_records", "join_pieces", "Task", "VideoResult", "Worker",
    "Tally", "face_displacement", "save_meshes",
]
