"""Rendering: the piecewise-bilinear mesh map, its inverse as remap tables, and frame warping.

A mesh is (rows, cols, 2): the OUTPUT position of every vertex of the uniform source grid; the
map F inside each cell and the coordinate convention are written out in `_map`. OpenCV's remap
samples pixel centre m for a map value m, i.e. continuous coordinate m + 0.5; the conversion
happens only in the remap tables.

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
