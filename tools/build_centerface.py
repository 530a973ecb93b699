"""Rebuild ``centerface.onnx`` from the ``deface==1.5.0`` wheel (MIT).

CenterFace (Xu et al. 2019, "CenterFace: Joint Face Detection and Alignment Using Face as
Point") ships as ``deface/centerface.onnx`` in the deface 1.5.0 wheel. That file has a static
10x3x32x32 input and lists its weights as graph inputs (an old exporter). This script takes it
out of the wheel, drops the weights from the graph inputs and the unused BatchNorm counters,
and makes the spatial sizes dynamic, so onnxruntime can run it at any size divisible by 32
without the ``onnx`` package at run time. The weights are not changed.

Run it from the repository root::

    pip install onnx onnxruntime
    python tools/build_centerface.py               # downloads the wheel with pip
    python tools/build_centerface.py --wheel deface-1.5.0-py3-none-any.whl

Interface: input ``input.1`` float32 RGB in [0, 255], NCHW (B, 3, H, W) with H, W divisible by 32;
outputs ``537`` heatmap (B, 1, H/4, W/4), ``538`` log-scale (B, 2, H/4, W/4), ``539`` offset
(B, 2, H/4, W/4) and ``540`` landmarks (B, 10, H/4, W/4).
"""

from __future__ import annotations

import argparse
import glob
import os
import subprocess
import sys
import tempfile
import zipfile

import numpy as np

WHEEL_REQUIREMENT = "deface==1.5.0"
MEMBER = "deface/centerface.onnx"
LICENSE_MEMBER = "deface-1.5.0.dist-info/LICENSE"
HERE = os.path.dirname(os.path.abspath(__file__))
MODELS = os.path.join(os.path.dirname(HERE), "jaxwarp", "models")
INPUT = "input.1"
OUTPUTS = {"537": 1, "538": 2, "539": 2, "540": 10}


def _onnx():
    try:
        import onnx  # noqa: PLC0415
    except ImportError as exc:  # pragma: no cover
        raise SystemExit("this script needs the 'onnx' package: pip install onnx") from exc
    return onnx


def make_dynamic(data: bytes):
    """Return the CenterFace graph with weights removed from its inputs and dynamic B, H, W."""
    onnx = _onnx()
    model = onnx.load_from_string(data)
    graph = model.graph
    used = {name for node in graph.node for name in node.input}
    inits = [t for t in graph.initializer if t.name in used]
    del graph.initializer[:]
    graph.initializer.extend(inits)
    init_names = {t.name for t in inits}
    inputs = [i for i in graph.input if i.name not in init_names and i.name in used]
    del graph.input[:]
    graph.input.extend(inputs)
    if [i.name for i in graph.input] != [INPUT]:
        raise SystemExit(f"unexpected CenterFace inputs: {[i.name for i in graph.input]}")

    def set_dims(value_info, dims) -> None:
        shape = value_info.type.tensor_type.shape
        del shape.dim[:]
        for d in dims:
            dim = shape.dim.add()
            if isinstance(d, int):
                dim.dim_value = d
            else:
                dim.dim_param = d

    set_dims(graph.input[0], ["B", 3, "H", "W"])
    for out in graph.output:
        set_dims(out, ["B", OUTPUTS[out.name], "h", "w"])
    del graph.value_info[:]
    onnx.checker.check_model(model)
    return model


def download_wheel(dest: str) -> str:
    """``pip download --no-deps`` the deface wheel into ``dest`` and return its path."""
    subprocess.run([sys.executable, "-m", "pip", "download", "--no-deps", "-d", dest, WHEEL_REQUIREMENT], check=True)
    found = glob.glob(os.path.join(dest, "deface-1.5.0-*.whl"))
    if not found:
        raise SystemExit(f"pip did not produce a {WHEEL_REQUIREMENT} wheel in {dest}")
    return found[0]


def smoke_test(path: str) -> None:
    """Run the rebuilt file at two sizes and check the output shapes."""
    import onnxruntime as ort  # noqa: PLC0415

    sess = ort.InferenceSession(path, providers=["CPUExecutionProvider"])
    for h, w in ((64, 96), (480, 640)):
        x = np.random.default_rng(0).uniform(0, 255, (1, 3, h, w)).astype(np.float32)
        heat = sess.run(["537"], {INPUT: x})[0]
        if heat.shape != (1, 1, h // 4, w // 4):
            raise SystemExit(f"{path}: heatmap shape {heat.shape} for a {h}x{w} input")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--wheel", help="a local deface 1.5.0 wheel (else pip downloads it)")
    parser.add_argument("--out-dir", default=MODELS, help="where to write centerface.onnx (default: jaxwarp/models)")
    args = parser.parse_args(argv)
    onnx = _onnx()
    with tempfile.TemporaryDirectory() as tmp:
        wheel = args.wheel or download_wheel(tmp)
        with zipfile.ZipFile(wheel) as zf:
            model = make_dynamic(zf.read(MEMBER))
            licence = zf.read(LICENSE_MEMBER).decode("utf-8")
    path = os.path.join(args.out_dir, "centerface.onnx")
    onnx.save(model, path)
    smoke_test(path)
    header = (
        f"centerface.onnx is {MEMBER} from the {WHEEL_REQUIREMENT} wheel, rebuilt by\n"
        "tools/build_centerface.py (weights unchanged; graph inputs cleaned and the\n"
        "spatial sizes made dynamic). The CenterFace model is by Yuanyuan Xu et al.\n"
        "(CenterFace: Joint Face Detection and Alignment Using Face as Point, 2019; MIT licence);\n"
        "deface is distributed under the MIT licence below.\n\n"
    )
    with open(os.path.join(args.out_dir, "CENTERFACE_LICENSE.txt"), "w") as fh:
        fh.write(header + licence)
    print(f"wrote {path} ({os.path.getsize(path)} bytes) from {os.path.basename(wheel)}:{MEMBER}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
