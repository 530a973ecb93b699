"""Start-up: the command line and the package import neither JAX nor onnxruntime until a
correction runs (`python -m bench.cli_startup` times `jaxwarp --help`)."""

import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
HEAVY = "sorted(m for m in sys.modules if m.split('.')[0] in ('jax', 'jaxlib', 'onnxruntime'))"


def _run(code):
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    return r.stdout.strip()


def test_importing_the_cli_loads_no_jax_or_onnxruntime():
    assert _run(f"import sys, jaxwarp.cli; print({HEAVY})") == "[]"


def test_help_and_bad_usage_load_no_jax():
    code = ("import sys, contextlib, io; from jaxwarp.cli import main\n"
            "for argv in (['--help'], ['correct', '--help'], ['demo', '--help'], ['info', '-h'],"
            " ['correct', 'a.mp4']):\n"
            "    with contextlib.redirect_stdout(io.StringIO()), "
            "contextlib.redirect_stderr(io.StringIO()):\n"
            "        try: main(argv)\n"
            "        except SystemExit: pass\n"
            f"print({HEAVY})")
    assert _run(code) == "[]"


def test_the_package_loads_the_core_on_first_use():
    out = _run(f"import sys, jaxwarp; a = {HEAVY}; jaxwarp.Corrector; b = {HEAVY}; "
               "print(a == [], 'jax' in b, sorted(set(jaxwarp.__all__) - set(dir(jaxwarp))))")
    assert out == "True True []"


def test_the_cli_modes_are_the_solvers():
    from jaxwarp.cli import MODES
    from jaxwarp.solve import MODES as SOLVER_MODES

    assert MODES == SOLVER_MODES
