"""The `jaxwarp` command line: `jaxwarp correct IN OUT`, `jaxwarp demo`, `jaxwarp info IN`.

One module per concern: `_parser` (arguments and help), `_focal` (focal length), `_undistort`
(lens undistortion), `_io` (sources and sinks), `_correct`, `_demo`, `_info` (the commands),
`_signals` (Ctrl-C and SIGTERM) and `_main`. The correction itself is `jaxwarp.Corrector`; JAX
and the models load only when a command needs them, so `jaxwarp --help` answers at once.

Errors are one line on stderr and a non-zero exit status (1; 2 for usage errors; 130 when
interrupted, 143 when terminated); an interrupted or failed run leaves no output behind.
"""

from ._common import MODES, CLIError
from ._focal import focal_from_args, read_focal_file
from ._main import main
from ._parser import build_parser
from ._undistort import Undistorter

__all__ = ["main", "build_parser", "CLIError", "read_focal_file", "focal_from_args",
           "Undistorter", "MODES"]
