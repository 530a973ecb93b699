"""Config checks its own fields: a bad value is refused with a message that names the field."""

import math

import pytest

from jaxwarp import Config, make_config

BASE = dict(height=120, width=160, rows=7, cols=9, face=32.0, smooth=1.0, edge=2.0,
            boundary=1024.0, line=2048.0, coherence=16.0, temporal=128.0)


@pytest.mark.parametrize("field, value, match", [
    ("tol_px", 0.0, "Config.tol_px must be a finite number of px > 0"),
    ("tol_px", -1e-3, "Config.tol_px"), ("tol_px", math.nan, "Config.tol_px"),
    ("tol_px", math.inf, "Config.tol_px"),
    ("max_iters", 0, "Config.max_iters must be an integer > 0"),
    ("max_iters", 2.5, "Config.max_iters must be an integer"),
    ("max_iters", math.inf, "Config.max_iters"),
    ("face", -1.0, "weight face must be finite and >= 0"),
    ("line", math.nan, "weight line must be a finite number"),
    ("temporal", "strong", "weight temporal"),
    ("boundary", 0.0, "boundary weight must be > 0"),
    ("rows", 1, r"at least 2x2.*Config.cols x Config.rows"),
    ("height", 1, "frame size must be at least 2x2"),
    ("face_expand", 0.0, "Config.face_expand"),
    ("region_softness", -0.5, "region_softness"),
    ("accel", -1.0, "weight accel must be finite and >= 0"),
    ("accel", math.inf, "weight accel must be a finite number"),
    ("accel", math.nan, "weight accel"),
    ("anchor", -1.0, "weight anchor must be finite and >= 0"),
    ("anchor", math.inf, "weight anchor must be a finite number"),
])
def test_a_bad_field_is_named(field, value, match):
    with pytest.raises(ValueError, match=match):
        Config(**{**BASE, field: value})
    if field not in ("height",):
        with pytest.raises(ValueError, match=match):
            make_config("default", height=120, width=160, **{field: value})


def test_good_values_are_normalised_and_hashable():
    c = Config(**{**BASE, "rows": 7.0, "max_iters": 50.0, "face": 4})
    assert c.rows == 7 and isinstance(c.rows, int) and c.max_iters == 50
    assert isinstance(c.face, float)
    assert hash(c) == hash(Config(**{**BASE, "max_iters": 50, "face": 4.0}))
    assert c.replace(tol_px=1e-3).tol_px == 1e-3
    with pytest.raises(ValueError, match="tol_px"):
        c.replace(tol_px=0)
