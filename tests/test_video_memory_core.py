"""Full mode's memory with the real core: perception, compact records, the segmented solve and
the second pass. Peak RSS on a 3x longer clip stays flat: within the allocator's noise (about 60
MB here). Solving all the frames as one block, as full mode used to, grows it by about 480 MB from
200 to 600 frames at this mesh (33 x 45)."""

import os
import subprocess
import sys

import pytest

from jaxwarp import video as V
from jaxwarp.testing import tone_clip

HERE = os.path.dirname(os.path.abspath(__file__))
RUN = ("import sys, resource; from jaxwarp.cli import main; code = main(sys.argv[1:]); "
       "print('PEAK_KB', resource.getrusage(resource.RUSAGE_SELF).ru_maxrss); sys.exit(code)")


def _peak_mb(args):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([os.path.dirname(HERE),
                                                       os.environ.get("PYTHONPATH", "")]))
    r = subprocess.run([sys.executable, "-c", RUN, *args], capture_output=True, text=True,
                       env=env, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    line = [ln for ln in r.stdout.splitlines() if ln.startswith("PEAK_KB")][0]
    return int(line.split()[1]) / 1024.0


def test_full_mode_peak_rss_is_flat_with_the_real_core(tmp_path):
    peaks = {}
    for n in (200, 600):  # both longer than one block (128 frames): segmented
        clip = tone_clip(str(tmp_path / f"c{n}.mp4"), n, width=128, height=96, fps=30,
                           preset="ultrafast")
        out = str(tmp_path / f"o{n}.mp4")
        peaks[n] = _peak_mb(["correct", clip, out, "--fov", "100", "--mode", "full", "-q",
                             "--x264-preset", "ultrafast", "--set", "rows=33", "--set",
                             "cols=45"])
        assert V.probe(out).frame_count == n
    print(peaks)
    assert peaks[600] - peaks[200] < 150.0, peaks
