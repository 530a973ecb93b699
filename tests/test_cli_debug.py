"""Debug overlays and similarity plots: drawn where they should be, readable, and correct."""

import numpy as np

from jaxwarp import debug as D
from jaxwarp.projection import stereographic_mesh, uniform_grid


def test_mesh_is_drawn_at_the_vertices():
    img = np.zeros((60, 80, 3), np.uint8)
    mesh = uniform_grid(60, 80, 3, 3)
    out = D.draw_mesh(img, mesh, color=(255, 0, 0), thickness=1)
    # Grid lines at x = 0, 40, 80 and y = 0, 30, 60 (continuous), i.e. pixel columns 39/40.
    assert out[10, 39:41, 0].max() > 120 and out[29:31, 10, 0].max() > 120  # anti-aliased
    assert out[15, 20].sum() == 0 and out[45, 60].sum() == 0


def test_face_boxes_are_labelled_in_their_track_colour():
    img = np.zeros((120, 160, 3), np.uint8)
    out = D.draw_faces(img, [(2, 40, 50, 100, 110)], thickness=2)
    col = np.array(D.track_color(2))
    assert np.all(out[80, 39:42].max(axis=0) == col)   # left edge of the box
    label_area = out[20:49, 40:100].reshape(-1, 3)
    assert (np.abs(label_area.astype(int) - col).sum(-1) == 0).sum() > 50  # label background
    assert (label_area.min(-1) > 200).sum() > 5                             # white text


def test_mask_is_tinted_and_lines_drawn():
    img = np.full((40, 40, 3), 100, np.uint8)
    mask = np.zeros((40, 40), bool)
    mask[10:20, 10:20] = True
    out = D.draw_mask(img, mask, color=(255, 0, 0), alpha=0.5)
    assert out[15, 15, 0] > 150 and tuple(out[30, 30]) == (100, 100, 100)
    out = D.draw_lines(img, np.array([[0, 35, 39, 35]]), thickness=1)
    assert np.any(out[34:37, 20] != 100) and tuple(out[5, 5]) == (100, 100, 100)


def test_similarity_fit_recovers_a_known_transform():
    g = uniform_grid(90, 120, 10, 13)
    st = stereographic_mesh(g, 90, 120, 100.0)
    a, b, tx, ty = 1.05, 0.02, 3.0, -2.0
    S = np.array([[a, -b], [b, a]])
    mesh = st @ S.T + [tx, ty]
    sim = D.similarity_from_meshes([mesh, mesh], [[(4, 20, 20, 60, 60)], []], g, st)
    assert np.allclose(sim[4][0], [a, b, tx, ty])
    assert np.all(np.isnan(sim[4][1]))  # absent in frame 1


def test_plot_and_writer(tmp_path):
    n = 30
    sim = {0: np.column_stack([np.linspace(1, 1.1, n), np.zeros(n), np.arange(n), np.ones(n)])}
    sim[0][10:15] = np.nan
    p = D.plot_similarity(sim, str(tmp_path / "s.png"))
    import cv2

    img = cv2.imread(p)
    assert img is not None and img.shape[0] > 400 and img.shape[1] > 600
    g = uniform_grid(48, 64, 4, 5)
    st = stereographic_mesh(g, 48, 64, 50.0)
    w = D.DebugWriter(str(tmp_path / "dbg"), every=2, grid=g)
    frame = np.zeros((48, 64, 3), np.uint8)
    for i in range(5):
        w.add(i, frame, frame, st + [i, 0], faces=[(7, 0, 0, 40, 40)], stereo_mesh=st)
    paths = w.finish(n_frames=5)
    assert sum(p.endswith(".png") and "overlay" in p for p in paths) == 3
    fitted = w.similarity(5)[7]
    assert np.allclose(fitted[:, 2], np.arange(5), atol=1e-9)  # t_x follows the shift


def test_labels_stay_inside_their_panel():
    grey = np.full((24, 32, 3), 100, np.uint8)
    out = D.side_by_side(grey, grey, gap=4, divider=(0, 0, 255),
                         labels=("frame 12  input: face regions, boxes, lines", "output: mesh"))
    assert np.all(out[:, 32:36] == (0, 0, 255))  # nothing drawn over the divider
    for panel in (out[:, :32], out[:, 36:]):
        assert (panel.min(axis=-1) > 150).any()  # white text in each panel
        assert (panel.max(axis=-1) == 0).any()  # on its black box
    corner, free = (np.full((40, 60, 3), 100, np.uint8) for _ in range(2))
    D.label(corner, "id 12", (55, 35))  # asked for at the corner: moved inside, whole
    D.label(free, "id 12", (2, 2))

    def box(img):
        ys, xs = np.nonzero(img.max(axis=-1) == 0)
        return xs.min(), xs.max(), ys.min(), ys.max()

    x0, x1, y0, y1 = box(corner)
    fx0, fx1, fy0, fy1 = box(free)
    assert (x1, y1) == (59, 39) and (x1 - x0, y1 - y0) == (fx1 - fx0, fy1 - fy0)


def test_overlay_of_a_tiny_frame_keeps_its_labels_apart():
    frame = np.full((24, 32, 3), 100, np.uint8)
    ov = D.overlay_panel(frame, frame, uniform_grid(24, 32, 3, 3), index=7)
    assert ov.shape == (24, 68, 3) and np.all(ov[:, 32:36] == 255)
