"""Regenerate render_cycle_mesh.npz: a solver mesh on which the renderer's Newton cycles.

Frame 0 of `bench.render`'s `solver` clip at 640x480 (`jaxwarp.correct_video`, default preset,
true inputs, four heads walking into the corners at 105 degrees), as the solver of commit
c31394e gave it. Near the top of the left and right borders the map bends so sharply across a
row of grid lines that Newton, started from the nodes' interpolant, jumps between two cells
and stops after its 30 steps some pixels off. `tests/test_render_newton_cycles.py` checks the
renderer's table there. The solver has moved since, so a rerun may give a mesh without the
problem: keep the file.

    python tests/data/make_render_cycle_mesh.py tests/data/render_cycle_mesh.npz
"""

import sys

import numpy as np

from bench.render import solver_meshes

if __name__ == "__main__":
    mesh = solver_meshes(480, 640, 8, "default")[0]
    np.savez_compressed(sys.argv[1], mesh=mesh, height=480, width=640)
