"""How fast does the command line answer? `jaxwarp --help` against a bare interpreter.

    python -m bench.cli_startup                 # 7 runs of each, medians
    python -m bench.cli_startup --repeats 15

Each command runs in a fresh interpreter (what a user pays), measured as wall time from the
process start to its exit. `python -c pass` in the same run is the floor: the ratio of the two
says what jaxwarp adds, whatever the machine's load (printed with the results). `import jaxwarp`
and `import jax` show what is left and what the lazy imports avoid. Target: `--help` under 1 s.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time

from bench._common import ROOT, git_commit

COMMANDS = [
    ("python -c pass", ["-c", "pass"]),
    ("python -m jaxwarp --help", ["-m", "jaxwarp", "--help"]),
    ("python -m jaxwarp correct --help", ["-m", "jaxwarp", "correct", "--help"]),
    ("python -c 'import jaxwarp'", ["-c", "import jaxwarp"]),
    ("python -c 'import jax'", ["-c", "import jax"]),
]


def time_command(args: list[str], repeats: int) -> list[float]:
    """Wall seconds of `python ARGS`, `repeats` times (stdout dropped)."""
    out = []
    for _ in range(repeats):
        t = time.perf_counter()
        subprocess.run([sys.executable, *args], cwd=ROOT, stdout=subprocess.DEVNULL, check=True)
        out.append(time.perf_counter() - t)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    print(f"bench.cli_startup: {args.repeats} runs each, commit {git_commit()}, load average "
          f"{' '.join(f'{v:.2f}' for v in os.getloadavg())} (before)", flush=True)
    base = None
    for name, cmd in COMMANDS:
        ts = time_command(cmd, args.repeats)
        med = statistics.median(ts)
        base = med if base is None else base
        print(f"{name:36s} median {med * 1e3:7.0f} ms  (min {min(ts) * 1e3:5.0f}, max "
              f"{max(ts) * 1e3:5.0f})  {med / base:6.1f}x python -c pass", flush=True)
    print(f"load average {' '.join(f'{v:.2f}' for v in os.getloadavg())} (after)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
