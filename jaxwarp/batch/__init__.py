"""Many videos: `jaxwarp batch`, on this machine (worker processes) or on a Ray cluster (actors).

One job model (`collect_jobs`: files, folders, globs, CSV manifests; outputs mirror the inputs),
one manifest (`Manifest`: content hash, settings and result per output, for resuming), one
scheduler (`run_batch`) over two pools with the same interface (`LocalPool`, `RayPool`), and one
worker (`Worker`) whose every video goes through `VideoJob.run(corrector, task)`.

Importing this package is light: the engines import JAX, the models and Ray when they start.
"""

from ._jobs import BatchError, Job, collect_jobs, content_hash, job_settings, settings_hash
from ._manifest import Decision, Manifest
from ._pool import Event, LocalPool, Pool
from ._report import COLUMNS, write_report
from ._run import BatchConfig, check_out_dir, partial_files, run_batch
from ._segments import Segment, join_pieces, plan_segments
from ._worker import CLICorrector, Task, VideoJob, VideoResult, Worker, face_displacement


def __getattr__(name):  # RayPool: Ray is imported only when asked for
    if name == "RayPool":
        from ._ray import RayPool

        return RayPool
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "BatchError", "Job", "collect_jobs", "content_hash", "job_settings", "settings_hash",
    "Decision", "Manifest", "Event", "Pool", "LocalPool", "RayPool", "COLUMNS", "write_report",
    "BatchConfig", "check_out_dir", "partial_files", "run_batch", "Segment", "join_pieces",
    "plan_segments", "CLICorrector", "Task", "VideoJob", "VideoResult", "Worker",
    "face_displacement",
]
