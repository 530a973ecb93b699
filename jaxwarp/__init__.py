"""jaxwarp: correct face distortion in wide-angle videos with a JAX spatio-temporal mesh solver."""

from . import projection

__version__ = "0.1.0"
