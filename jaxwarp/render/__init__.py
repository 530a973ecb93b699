"""Rendering: the piecewise-bilinear mesh map, its inverse as remap tables, and frame warping.

A mesh is (rows, cols, 2): the OUTPUT position (x, y) of every vertex of the uniform source grid
(`projection.uniform_grid`), vertex (r, c) sitting at (c*gx, r*gy) with gx = W/(cols-1) and
gy = H/(rows-1). Inside grid cell (r, c) a source point s with local coordinates
a = s_x/gx - c, b = s_y/gy - r in [0, 1] maps to

    F(s) = P00 + a (P01 - P00) + b (P10 - P00) + a b (P11 - P10 - P01 + P00),

P_ij = mesh[r + i, c + j]. Coordinates are continuous: the image spans [0, W] x [0, H] and pixel
(i, j) covers [j, j+1) x [i, i+1). OpenCV's remap samples pixel centre m for a map value m, i.e.
continuous coordinate m + 0.5; the conversion happens only in the remap tables.

- `warp_points`, `warp_jacobian`, `invert_points`: F, dF/ds and F^-1 at points (`_map`).
- `Renderer`: one per video; the inverse on nested node grids, its error bounded against the
  exact inverse (`_bound`), fixed-point tables, `cv2.remap` (`_renderer`).
- `inverse_maps`, `remap_frame`, `render_frame`: the same as plain functions.
"""

from ._map import invert_points, warp_jacobian, warp_points
from ._renderer import QUANTISATION_PX, Renderer, RenderStats, inverse_maps, remap_frame, render_frame

__all__ = [
    "warp_points",
    "warp_jacobian",
    "invert_points",
    "inverse_maps",
    "remap_frame",
    "render_frame",
    "Renderer",
    "RenderStats",
    "QUANTISATION_PX",
]
