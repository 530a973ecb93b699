"""The paper's global-projection baselines, as remap maps or meshes, and the FIR mesh filter.

The paper compares against stereographic, Pannini (Sharpless et al. 2010), Mercator and Zorin-Barr
(1995) global projections, against Shih et al. 2019 run per frame, and against Shih et al. with a
temporal FIR filter on its meshes (Sec. "Performance Evaluations", Fig. "Comparisons"). This module
implements the global projections itself (no OpenCV warpers: their stereographic pole is not on
the optical axis by default and their Pannini family is a different one).

The input is a perspective image with focal `f` px and optical centre `c = (W/2, H/2)`. A pixel
`p` is the ray `(x, y, 1)` with `(x, y) = (p - c) / f`. Each projection maps that ray to plane
coordinates `q` with unit scale at the centre (all of them agree with perspective to first order
there), and the output pixel is `c + s f q`. The zoom `s` comes from `fit`:

- `"crop"` (the paper's figures): the largest zoom-out whose output frame lies wholly inside the
  projected image, so no pixel is empty and some content is cut off;
- `"pad"`: the whole projected image fits inside the frame, with black around its curved border;
- `"none"`: s = 1.

Projections, for the ray at longitude `lon = atan(x)` and angle `theta` from the optical axis:

- `perspective`: q = (x, y), the identity.
- `stereographic`: radial, |q| = 2 tan(theta/2), pole on the optical axis.
- `mercator`: q = (lon, asinh(y / sqrt(1 + x^2))) (conformal, vertical axis straight).
- `pannini` with parameter d (Sharpless et al.): the ray goes to the unit cylinder, then is
  projected from the point at distance d behind the axis: S = (d + 1)/(d + cos lon),
  q = (S sin lon, S y / sqrt(1 + x^2)). d = 0 is perspective, d = 1 the classic Pannini.
- `zorin-barr` with parameter lam in [0, 1] (Zorin and Barr 1995): the radial blend
  r' = lam r + (1 - lam) R st(r) / st(R) of perspective r = tan theta and stereographic
  st(r) = 2 tan(theta/2) = 2 (sqrt(1 + r^2) - 1) / r, normalised to agree at the frame's
  half-diagonal R; lam = 1 is perspective, lam = 0 stereographic.

Maps follow the convention of `cv2.remap`: `map_x[i, j]`, `map_y[i, j]` are the source pixel
coordinates (pixel centres at integers) of output pixel (i, j). Meshes are output positions of the
uniform source grid (jaxwarp's mesh convention), so they can be drawn and blended like ours.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Iterable, Iterator, Sequence

import numpy as np

from .projection import uniform_grid

__all__ = [
    "METHODS",
    "GLOBAL_METHODS",
    "Projection",
    "get_projection",
    "projection_scale",
    "inverse_map",
    "forward_points",
    "baseline_mesh",
    "apply_map",
    "blend_map",
    "GlobalWarp",
    "DEFAULT_FIR_TAPS",
    "fir_taps",
    "fir_filter_meshes",
    "FIRMeshFilter",
]

GLOBAL_METHODS = ("perspective", "stereographic", "pannini", "mercator", "zorin-barr")
METHODS = ("ours",) + GLOBAL_METHODS + ("shih", "shih-fir")
FITS = ("crop", "pad", "none")

_HALF_PI = 0.5 * math.pi
_EPS = 1e-12


# --------------------------------------------------------------------------------------------
# Projections in normalised coordinates (ray (x, y, 1)) -> plane coordinates q, and back.
# Inverses return NaN for plane points that no forward ray reaches.
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Projection:
    """A projection: `forward(x, y) -> (u, v)` and `inverse(u, v) -> (x, y)` (NaN outside)."""

    name: str
    forward: Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]
    inverse: Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]


def _perspective() -> Projection:
    return Projection("perspective", lambda x, y: (x, y), lambda u, v: (u, v))


def _radial(name: str, fwd_r, inv_r) -> Projection:
    """A projection that only changes the distance from the centre: r -> g(r)."""

    def forward(x, y):
        r = np.hypot(x, y)
        g = fwd_r(r)
        ratio = np.where(r > _EPS, g / np.where(r > _EPS, r, 1.0), 1.0)
        return x * ratio, y * ratio

    def inverse(u, v):
        rho = np.hypot(u, v)
        r = inv_r(rho)
        ratio = np.where(rho > _EPS, r / np.where(rho > _EPS, rho, 1.0), 1.0)
        return u * ratio, v * ratio

    return Projection(name, forward, inverse)


def _stereo_r(r):
    """2 tan(theta/2) for r = tan theta, written without theta: 2 r / (1 + sqrt(1 + r^2))."""
    return 2.0 * r / (1.0 + np.sqrt(1.0 + r * r))


def _stereographic() -> Projection:
    def inv(rho):
        theta = 2.0 * np.arctan(0.5 * rho)
        with np.errstate(invalid="ignore"):
            return np.where(theta < _HALF_PI - 1e-9, np.tan(theta), np.nan)

    return _radial("stereographic", _stereo_r, inv)


def _zorin_barr(lam: float, r_max: float) -> Projection:
    if not (0.0 <= lam <= 1.0):
        raise ValueError(f"zorin-barr lambda must be in [0, 1], got {lam!r}")
    if not (r_max > 0):
        raise ValueError("zorin-barr needs the frame's half-diagonal (in focal units) > 0")
    k = r_max / float(_stereo_r(np.float64(r_max)))  # stereographic part agrees at R

    def fwd(r):
        return lam * r + (1.0 - lam) * k * _stereo_r(r)

    # Monotone in r: invert with a dense table (r up to far outside the frame).
    r_tab = np.concatenate([np.linspace(0.0, 4.0 * r_max, 16385)[:-1],
                            np.geomspace(4.0 * r_max, 1e4 * max(r_max, 1.0), 4096)])
    g_tab = fwd(r_tab)
    g_lim = (1.0 - lam) * k * 2.0 if lam == 0.0 else np.inf  # stereographic's supremum

    def inv(rho):
        r = np.interp(rho, g_tab, r_tab)
        # Newton polish (g is smooth, g' > 0).
        for _ in range(2):
            s = np.sqrt(1.0 + r * r)
            dst = 2.0 / (s * (1.0 + s))  # d/dr of 2r/(1+s)
            g = lam * r + (1.0 - lam) * k * 2.0 * r / (1.0 + s)
            dg = lam + (1.0 - lam) * k * dst
            r = np.maximum(r - (g - rho) / dg, 0.0)
        return np.where((rho < g_lim) & (rho <= g_tab[-1]), r, np.nan)

    return _radial("zorin-barr", fwd, inv)


def _mercator() -> Projection:
    def forward(x, y):
        return np.arctan(x), np.arcsinh(y / np.sqrt(1.0 + x * x))

    def inverse(u, v):
        with np.errstate(invalid="ignore"):
            ok = np.abs(u) < _HALF_PI - 1e-9
            x = np.where(ok, np.tan(u), np.nan)
            y = np.where(ok, np.sinh(v) / np.cos(u), np.nan)
        return x, y

    return Projection("mercator", forward, inverse)


def _pannini(d: float) -> Projection:
    if not (d >= 0 and math.isfinite(d)):
        raise ValueError(f"pannini d must be finite and >= 0, got {d!r}")

    def forward(x, y):
        lon = np.arctan(x)
        s = (d + 1.0) / (d + np.cos(lon))
        return s * np.sin(lon), s * y / np.sqrt(1.0 + x * x)

    def inverse(u, v):
        t = u / (d + 1.0)
        t2 = t * t
        disc = t2 * t2 * d * d - (t2 + 1.0) * (t2 * d * d - 1.0)
        with np.errstate(invalid="ignore"):
            c = (-t2 * d + np.sqrt(np.maximum(disc, 0.0))) / (t2 + 1.0)  # cos(lon)
            ok = (disc >= 0) & (c > 1e-9)
            sin_lon = t * (d + c)
            s = (d + 1.0) / (d + c)
            x = np.where(ok, sin_lon / np.where(ok, c, 1.0), np.nan)
            h = v / s  # height on the unit cylinder = y / sqrt(1 + x^2)
            y = np.where(ok, h / np.where(ok, c, 1.0), np.nan)
        return x, y

    return Projection("pannini", forward, inverse)


def get_projection(method: str, *, height: int | None = None, width: int | None = None,
                   focal: float | None = None, pannini_d: float = 1.0,
                   zorin_barr_lambda: float = 0.5) -> Projection:
    """The named projection. `zorin-barr` needs the frame size and focal (for its R)."""
    if method == "perspective":
        return _perspective()
    if method == "stereographic":
        return _stereographic()
    if method == "mercator":
        return _mercator()
    if method == "pannini":
        return _pannini(float(pannini_d))
    if method == "zorin-barr":
        if height is None or width is None or focal is None:
            raise ValueError("zorin-barr needs height, width and focal")
        return _zorin_barr(float(zorin_barr_lambda), 0.5 * math.hypot(width, height) / focal)
    raise ValueError(f"unknown projection {method!r}; choose one of {GLOBAL_METHODS}")


# --------------------------------------------------------------------------------------------
# Fitting the projected image to the frame
# --------------------------------------------------------------------------------------------


def _border_points(height: int, width: int, n: int = 256) -> np.ndarray:
    t = np.linspace(0.0, 1.0, n)
    top = np.stack([t * width, np.zeros_like(t)], -1)
    bottom = np.stack([t * width, np.full_like(t, height)], -1)
    left = np.stack([np.zeros_like(t), t * height], -1)
    right = np.stack([np.full_like(t, width), t * height], -1)
    return np.concatenate([top, bottom, left, right])


def _to_plane(points_px, height, width, focal, proj):
    cx, cy = 0.5 * width, 0.5 * height
    x = (points_px[..., 0] - cx) / focal
    y = (points_px[..., 1] - cy) / focal
    return proj.forward(x, y)


def _from_plane(u, v, height, width, focal, proj):
    x, y = proj.inverse(u, v)
    return 0.5 * width + focal * x, 0.5 * height + focal * y


def projection_scale(proj: Projection, height: int, width: int, focal: float,
                     fit: str = "crop") -> float:
    """The zoom s for `fit` (see the module doc): output pixel = c + s f q."""
    if fit not in FITS:
        raise ValueError(f"fit must be one of {FITS}, got {fit!r}")
    if fit == "none" or proj.name == "perspective":
        return 1.0
    border = _border_points(height, width)
    if fit == "pad":
        u, v = _to_plane(border, height, width, focal, proj)
        # The projected frame's extent from the centre (symmetric projections: max |u|, |v|).
        su = 0.5 * width / (focal * np.max(np.abs(u)))
        sv = 0.5 * height / (focal * np.max(np.abs(v)))
        return float(min(su, sv))

    # crop: the largest s (most content) whose output frame maps inside the source frame.
    def inside(s: float) -> bool:
        u = (border[:, 0] - 0.5 * width) / (s * focal)
        v = (border[:, 1] - 0.5 * height) / (s * focal)
        x, y = _from_plane(u, v, height, width, focal, proj)
        tol = 1e-6 * max(width, height)
        return bool(np.all(np.isfinite(x)) and np.all(x >= -tol) and np.all(x <= width + tol)
                    and np.all(y >= -tol) and np.all(y <= height + tol))

    lo, hi = 1e-3, 1.0
    while not inside(hi):  # s = 1 is not always inside (e.g. zorin-barr's R normalisation)
        hi *= 2.0
        if hi > 1e3:
            raise ValueError(f"cannot fit {proj.name} in the frame")
    # Smaller s shows more of the plane; find the smallest s that stays inside.
    lo = hi
    while inside(lo) and lo > 1e-4:
        lo *= 0.5
    # Now inside(hi) and not inside(lo); bisect.
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if inside(mid):
            hi = mid
        else:
            lo = mid
    return float(hi)


# --------------------------------------------------------------------------------------------
# Maps and meshes
# --------------------------------------------------------------------------------------------


def inverse_map(method: str, height: int, width: int, focal: float, *, fit: str = "crop",
                out_height: int | None = None, out_width: int | None = None,
                pannini_d: float = 1.0, zorin_barr_lambda: float = 0.5,
                dtype=np.float32) -> tuple[np.ndarray, np.ndarray]:
    """(map_x, map_y) for `cv2.remap`: the source pixel of every output pixel (NaN-free: pixels
    with no source get -1, outside the frame, which remap fills with the border value)."""
    proj = get_projection(method, height=height, width=width, focal=focal, pannini_d=pannini_d,
                          zorin_barr_lambda=zorin_barr_lambda)
    oh, ow = int(out_height or height), int(out_width or width)
    s = projection_scale(proj, height, width, focal, fit)
    # Output pixel centres in continuous coordinates, about the output centre.
    jj = (np.arange(ow, dtype=np.float64) + 0.5 - 0.5 * ow) / (s * focal)
    ii = (np.arange(oh, dtype=np.float64) + 0.5 - 0.5 * oh) / (s * focal)
    u, v = np.meshgrid(jj, ii)
    sx, sy = _from_plane(u, v, height, width, focal, proj)
    # Continuous -> remap's pixel-index coordinates (pixel centre (j+0.5) -> j).
    mx, my = sx - 0.5, sy - 0.5
    bad = ~(np.isfinite(mx) & np.isfinite(my))
    mx[bad] = -1e4
    my[bad] = -1e4
    return mx.astype(dtype), my.astype(dtype)


def forward_points(method: str, points: np.ndarray, height: int, width: int, focal: float, *,
                   fit: str = "crop", pannini_d: float = 1.0,
                   zorin_barr_lambda: float = 0.5) -> np.ndarray:
    """Output positions (..., 2) of source points (..., 2) under a global projection."""
    proj = get_projection(method, height=height, width=width, focal=focal, pannini_d=pannini_d,
                          zorin_barr_lambda=zorin_barr_lambda)
    s = projection_scale(proj, height, width, focal, fit)
    p = np.asarray(points, dtype=np.float64)
    u, v = _to_plane(p, height, width, focal, proj)
    return np.stack([0.5 * width + s * focal * u, 0.5 * height + s * focal * v], -1)


def baseline_mesh(method: str, height: int, width: int, focal: float, rows: int, cols: int, *,
                  fit: str = "crop", pannini_d: float = 1.0,
                  zorin_barr_lambda: float = 0.5) -> np.ndarray:
    """The (rows, cols, 2) mesh of a global projection: output positions of the uniform grid."""
    grid = uniform_grid(height, width, rows, cols)
    return forward_points(method, grid, height, width, focal, fit=fit, pannini_d=pannini_d,
                          zorin_barr_lambda=zorin_barr_lambda)


def blend_map(map_x: np.ndarray, map_y: np.ndarray, strength: float) -> tuple[np.ndarray, np.ndarray]:
    """Blend an inverse map toward the identity: strength 0 gives the input, 1 the map."""
    if strength >= 1.0:
        return map_x, map_y
    h, w = map_x.shape
    jx = np.arange(w, dtype=map_x.dtype)[None, :]
    iy = np.arange(h, dtype=map_y.dtype)[:, None]
    s = np.float32(strength)
    return (jx + s * (map_x - jx)).astype(map_x.dtype), (iy + s * (map_y - iy)).astype(map_y.dtype)


def apply_map(frame: np.ndarray, map_x: np.ndarray, map_y: np.ndarray) -> np.ndarray:
    """Warp a frame by an inverse map (bilinear, black outside)."""
    import cv2

    return cv2.remap(frame, map_x, map_y, interpolation=cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_CONSTANT, borderValue=(0, 0, 0))


class GlobalWarp:
    """A global projection applied to a stream of frames; maps are cached per focal (zoom)."""

    def __init__(self, method: str, height: int, width: int, *, fit: str = "crop",
                 strength: float = 1.0, pannini_d: float = 1.0, zorin_barr_lambda: float = 0.5,
                 cache_size: int = 8):
        if method not in GLOBAL_METHODS:
            raise ValueError(f"not a global projection: {method!r}")
        self.method, self.height, self.width = method, int(height), int(width)
        self.fit, self.strength = fit, float(strength)
        self.pannini_d, self.zorin_barr_lambda = float(pannini_d), float(zorin_barr_lambda)
        self._cache: dict[float, tuple[np.ndarray, np.ndarray]] = {}
        self._cache_size = int(cache_size)

    def maps(self, focal: float) -> tuple[np.ndarray, np.ndarray]:
        key = round(float(focal), 3)
        m = self._cache.get(key)
        if m is None:
            m = inverse_map(self.method, self.height, self.width, key, fit=self.fit,
                            pannini_d=self.pannini_d, zorin_barr_lambda=self.zorin_barr_lambda)
            m = blend_map(*m, self.strength)
            if len(self._cache) >= self._cache_size:
                self._cache.pop(next(iter(self._cache)))
            self._cache[key] = m
        return m

    def mesh(self, focal: float, rows: int, cols: int) -> np.ndarray:
        grid = uniform_grid(self.height, self.width, rows, cols)
        m = baseline_mesh(self.method, self.height, self.width, focal, rows, cols, fit=self.fit,
                          pannini_d=self.pannini_d, zorin_barr_lambda=self.zorin_barr_lambda)
        return grid + self.strength * (m - grid)

    def __call__(self, frame: np.ndarray, focal: float) -> np.ndarray:
        if self.method == "perspective" or self.strength == 0.0:
            return frame
        return apply_map(frame, *self.maps(focal))


# --------------------------------------------------------------------------------------------
# Temporal FIR filter on meshes (the paper's "Shih et al. + FIR" baseline)
# --------------------------------------------------------------------------------------------

#: Default taps: a 7-tap binomial (Gaussian-like) low-pass, centred.
DEFAULT_FIR_TAPS = (1.0, 6.0, 15.0, 20.0, 15.0, 6.0, 1.0)


def fir_taps(taps: int | Sequence[float] | None = None) -> np.ndarray:
    """Normalised, odd-length, centred taps: None -> the default binomial; an int n -> n-tap box."""
    if taps is None:
        t = np.asarray(DEFAULT_FIR_TAPS, dtype=np.float64)
    elif isinstance(taps, (int, np.integer)):
        if taps < 1:
            raise ValueError(f"need at least one tap, got {taps}")
        t = np.ones(int(taps), dtype=np.float64)
    else:
        t = np.asarray(list(taps), dtype=np.float64)
    if t.ndim != 1 or t.size == 0 or t.size % 2 == 0:
        raise ValueError(f"FIR taps must be an odd-length 1-D sequence, got {t.size} taps")
    if not np.all(np.isfinite(t)) or t.sum() <= 0:
        raise ValueError("FIR taps must be finite with a positive sum")
    return t / t.sum()


def fir_filter_meshes(meshes: np.ndarray, taps: int | Sequence[float] | None = None) -> np.ndarray:
    """Filter a mesh sequence (N, rows, cols, 2) over time with centred FIR `taps`.

    Output n = sum_k taps[k] meshes[n + k - K] (K = len(taps)//2); at the ends the taps that fall
    outside the sequence are dropped and the rest renormalised, so a constant sequence is kept
    exactly and the output has as many frames as the input.
    """
    m = np.asarray(meshes, dtype=np.float64)
    if m.ndim < 1 or m.shape[0] == 0:
        raise ValueError("need at least one mesh")
    t = fir_taps(taps)
    k = t.size // 2
    n = m.shape[0]
    out = np.zeros_like(m)
    wsum = np.zeros(n)
    for j, w in enumerate(t):
        off = j - k  # output n uses input n + off
        lo, hi = max(0, -off), min(n, n - off)
        if hi <= lo:
            continue
        out[lo:hi] += w * m[lo + off:hi + off]
        wsum[lo:hi] += w
    return out / wsum.reshape((n,) + (1,) * (m.ndim - 1))


class FIRMeshFilter:
    """Streaming form of `fir_filter_meshes`: push meshes in order, get filtered ones out with a
    delay of len(taps)//2 frames; `finish()` returns the rest. Same numbers as the batch filter."""

    def __init__(self, taps: int | Sequence[float] | None = None):
        self.taps = fir_taps(taps)
        self.k = self.taps.size // 2
        self._buf: list[tuple[int, np.ndarray]] = []  # last 2k+1 meshes with their index
        self._next_out = 0
        self._count = 0

    @property
    def delay(self) -> int:
        return self.k

    def _emit(self, n: int, last: int) -> np.ndarray:
        acc = None
        wsum = 0.0
        by_index = dict(self._buf)
        for j, w in enumerate(self.taps):
            i = n + j - self.k
            if 0 <= i <= last and i in by_index:
                acc = w * by_index[i] if acc is None else acc + w * by_index[i]
                wsum += w
        return acc / wsum

    def push(self, index: int, mesh: np.ndarray) -> list[tuple[int, np.ndarray]]:
        if index != self._count:
            raise ValueError(f"meshes must come in order: expected {self._count}, got {index}")
        self._buf.append((index, np.asarray(mesh, dtype=np.float64)))
        self._count += 1
        out = []
        while self._next_out + self.k < self._count:
            out.append((self._next_out, self._emit(self._next_out, self._count - 1)))
            self._next_out += 1
        # Keep only what later outputs need: indices >= next_out - k.
        self._buf = [(i, m) for i, m in self._buf if i >= self._next_out - self.k]
        return out

    def finish(self) -> list[tuple[int, np.ndarray]]:
        out = []
        while self._next_out < self._count:
            out.append((self._next_out, self._emit(self._next_out, self._count - 1)))
            self._next_out += 1
        self._buf = []
        return out
