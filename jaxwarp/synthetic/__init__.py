"""Synthetic wide-angle clips with exact geometry (numpy + OpenCV only).

- `make_scene`: the demo's clip: heads moving toward the corners of a brick wall.
- `render_scene`: any clip of sphere heads at given 3-D positions in front of a wall.
- `jaxwarp.synthetic.training` and `jaxwarp.synthetic.held_out`: the randomised scene suite, a
  training set to tune on and a held-out set drawn from other seeds and other parameter ranges.
  Neither is imported here: code that tunes imports the training set alone.
"""

from ._render import HEAD_RADIUS, cap_landmarks, sphere_silhouette
from ._scene import DETECTOR_BOX, Scene, detector_box, make_scene, render_scene
from ._textures import face_texture, head_texture

__all__ = ["Scene", "make_scene", "render_scene", "detector_box", "DETECTOR_BOX", "face_texture",
           "head_texture", "sphere_silhouette", "cap_landmarks", "HEAD_RADIUS"]
