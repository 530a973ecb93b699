"""Streaming memory bound: peak RSS does not grow with the video's length.

The CLI runs in a subprocess (with the stand-in core, so this measures the decode / process /
encode plumbing, in `full` mode's two passes and in `window` mode) on a short and a 10x longer
clip. Holding the frames would cost 147 KB a frame here, about 53 MB for the extra 360 frames.
"""

import os
import subprocess
import sys

import pytest

from jaxwarp import video as V
from jaxwarp.testing import tone_clip

HERE = os.path.dirname(os.path.abspath(__file__))
RUN = (
    "import sys, resource, cli_fakes; cli_fakes.install(); from jaxwarp.cli import main; "
    "code = main(sys.argv[1:]); "
    "print('PEAK_KB', resource.getrusage(resource.RUSAGE_SELF).ru_maxrss); sys.exit(code)"
)


def _peak_mb(args):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([HERE, os.path.dirname(HERE),
                                                       os.environ.get("PYTHONPATH", "")]))
    r = subprocess.run([sys.executable, "-c", RUN, *args], capture_output=True, text=True,
                       env=env, timeout=120)
    assert r.returncode == 0, r.stderr
    line = [ln for ln in r.stdout.splitlines() if ln.startswith("PEAK_KB")][0]
    return int(line.split()[1]) / 1024.0


@pytest.fixture(scope="module")
def clips(tmp_path_factory):
    d = tmp_path_factory.mktemp("mem")
    return {n: tone_clip(str(d / f"c{n}.mp4"), n, width=256, height=192, fps=30,
                           preset="ultrafast") for n in (40, 400)}


@pytest.mark.parametrize("mode", ["full", "window"])
def test_peak_rss_is_flat_in_the_video_length(clips, tmp_path, mode):
    peaks = {}
    for n, clip in clips.items():
        out = str(tmp_path / f"o{n}.mp4")
        peaks[n] = _peak_mb(["correct", clip, out, "--fov", "100", "--mode", mode, "-q",
                             "--x264-preset", "ultrafast"])
        assert V.probe(out).frame_count == n
    print(mode, peaks)
    assert peaks[400] - peaks[40] < 20.0, peaks
