"""The TFLite-to-ONNX converter in tools/build_selfie_segmentation.py, op by op.

A small TFLite graph using every op of the selfie-segmentation models is written with the
``tflite`` package's flatbuffer builders, converted, run with onnxruntime and compared with a
NumPy implementation of TFLite's semantics. Needs the build tools (``pip install onnx tflite``);
skipped without them.
"""

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

tflite = pytest.importorskip("tflite")
onnx = pytest.importorskip("onnx")
flatbuffers = pytest.importorskip("flatbuffers")
ort = pytest.importorskip("onnxruntime")

SCRIPT = Path(__file__).resolve().parents[1] / "tools" / "build_selfie_segmentation.py"


def load_converter():
    name = "jaxwarp_build_selfie_segmentation"
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, SCRIPT)
        mod = importlib.util.module_from_spec(spec)
        sys.modules[name] = mod  # dataclasses look their module up while the class is created
        spec.loader.exec_module(mod)
    return sys.modules[name]


class GraphBuilder:
    """Collects tensors, buffers and ops, then writes a one-subgraph TFLite flatbuffer."""

    def __init__(self):
        self.b = flatbuffers.Builder(1024)
        self.tensors = []  # (name, shape, type, buffer index)
        self.buffers = [None]  # buffer 0 is the empty one
        self.codes = []  # (builtin code, custom name)
        self.ops = []  # (code index, inputs, outputs, options type, options builder, custom bytes)

    def tensor(self, name, shape, dtype=tflite.TensorType.FLOAT32, data=None):
        buf = 0
        if data is not None:
            self.buffers.append(np.ascontiguousarray(data).tobytes())
            buf = len(self.buffers) - 1
        self.tensors.append((name, list(shape), dtype, buf))
        return len(self.tensors) - 1

    def op(self, code, inputs, outputs, opt_type=0, opt_fn=None, custom=None, custom_bytes=None):
        key = (code, custom)
        if key not in self.codes:
            self.codes.append(key)
        self.ops.append((self.codes.index(key), inputs, outputs, opt_type, opt_fn, custom_bytes))

    def _ivec(self, start, values):
        start(self.b, len(values))
        for v in reversed(values):
            self.b.PrependInt32(v)
        return self.b.EndVector()

    def finish(self, inputs, outputs):
        b, t = self.b, tflite
        buf_offs = []
        for data in self.buffers:
            vec = b.CreateByteVector(data) if data else None
            t.BufferStart(b)
            if vec is not None:
                t.BufferAddData(b, vec)
            buf_offs.append(t.BufferEnd(b))
        ten_offs = []
        for name, shape, dtype, buf in self.tensors:
            nm = b.CreateString(name)
            shp = self._ivec(t.TensorStartShapeVector, shape)
            t.TensorStart(b)
            t.TensorAddShape(b, shp)
            t.TensorAddType(b, dtype)
            t.TensorAddBuffer(b, buf)
            t.TensorAddName(b, nm)
            ten_offs.append(t.TensorEnd(b))
        op_offs = []
        for code, ins, outs, opt_type, opt_fn, custom_bytes in self.ops:
            iv = self._ivec(t.OperatorStartInputsVector, ins)
            ov = self._ivec(t.OperatorStartOutputsVector, outs)
            opt = opt_fn(b) if opt_fn else None
            cv = b.CreateByteVector(custom_bytes) if custom_bytes else None
            t.OperatorStart(b)
            t.OperatorAddOpcodeIndex(b, code)
            t.OperatorAddInputs(b, iv)
            t.OperatorAddOutputs(b, ov)
            if opt is not None:
                t.OperatorAddBuiltinOptionsType(b, opt_type)
                t.OperatorAddBuiltinOptions(b, opt)
            if cv is not None:
                t.OperatorAddCustomOptions(b, cv)
            op_offs.append(t.OperatorEnd(b))
        code_offs = []
        for code, custom in self.codes:
            cs = b.CreateString(custom) if custom else None
            t.OperatorCodeStart(b)
            t.OperatorCodeAddBuiltinCode(b, code)
            t.OperatorCodeAddDeprecatedBuiltinCode(b, min(code, 127))
            if cs is not None:
                t.OperatorCodeAddCustomCode(b, cs)
            code_offs.append(t.OperatorCodeEnd(b))

        def table_vec(start, offs):
            start(b, len(offs))
            for o in reversed(offs):
                b.PrependUOffsetTRelative(o)
            return b.EndVector()

        tv = table_vec(t.SubGraphStartTensorsVector, ten_offs)
        opv = table_vec(t.SubGraphStartOperatorsVector, op_offs)
        iv = self._ivec(t.SubGraphStartInputsVector, inputs)
        ov = self._ivec(t.SubGraphStartOutputsVector, outputs)
        t.SubGraphStart(b)
        t.SubGraphAddTensors(b, tv)
        t.SubGraphAddOperators(b, opv)
        t.SubGraphAddInputs(b, iv)
        t.SubGraphAddOutputs(b, ov)
        sg = t.SubGraphEnd(b)
        sgv = table_vec(t.ModelStartSubgraphsVector, [sg])
        cv = table_vec(t.ModelStartOperatorCodesVector, code_offs)
        bv = table_vec(t.ModelStartBuffersVector, buf_offs)
        t.ModelStart(b)
        t.ModelAddVersion(b, 3)
        t.ModelAddSubgraphs(b, sgv)
        t.ModelAddOperatorCodes(b, cv)
        t.ModelAddBuffers(b, bv)
        b.Finish(t.ModelEnd(b), file_identifier=b"TFL3")
        return bytes(b.Output())


def conv_opts(stride, act):
    def make(b):
        tflite.Conv2DOptionsStart(b)
        tflite.Conv2DOptionsAddPadding(b, tflite.Padding.SAME)
        tflite.Conv2DOptionsAddStrideW(b, stride)
        tflite.Conv2DOptionsAddStrideH(b, stride)
        tflite.Conv2DOptionsAddFusedActivationFunction(b, act)
        tflite.Conv2DOptionsAddDilationWFactor(b, 1)
        tflite.Conv2DOptionsAddDilationHFactor(b, 1)
        return tflite.Conv2DOptionsEnd(b)
    return make


def dw_opts(b):
    tflite.DepthwiseConv2DOptionsStart(b)
    tflite.DepthwiseConv2DOptionsAddPadding(b, tflite.Padding.SAME)
    tflite.DepthwiseConv2DOptionsAddStrideW(b, 1)
    tflite.DepthwiseConv2DOptionsAddStrideH(b, 1)
    tflite.DepthwiseConv2DOptionsAddDepthMultiplier(b, 1)
    tflite.DepthwiseConv2DOptionsAddDilationWFactor(b, 1)
    tflite.DepthwiseConv2DOptionsAddDilationHFactor(b, 1)
    return tflite.DepthwiseConv2DOptionsEnd(b)


def mean_opts(b):
    tflite.ReducerOptionsStart(b)
    tflite.ReducerOptionsAddKeepDims(b, True)
    return tflite.ReducerOptionsEnd(b)


def resize_opts(b):
    tflite.ResizeBilinearOptionsStart(b)
    tflite.ResizeBilinearOptionsAddHalfPixelCenters(b, True)
    return tflite.ResizeBilinearOptionsEnd(b)


def add_opts(b):
    tflite.AddOptionsStart(b)
    tflite.AddOptionsAddFusedActivationFunction(b, tflite.ActivationFunctionType.RELU)
    return tflite.AddOptionsEnd(b)


# --- NumPy references with TFLite semantics (NHWC) -----------------------------------------------


def np_conv(x, w, bias, stride, depthwise=False):
    n, h, wd, c = x.shape
    k = w.shape[1]
    oh, ow = -(-h // stride), -(-wd // stride)
    ph = max((oh - 1) * stride + k - h, 0)
    pw = max((ow - 1) * stride + k - wd, 0)
    xp = np.pad(x, ((0, 0), (ph // 2, ph - ph // 2), (pw // 2, pw - pw // 2), (0, 0)))
    out = np.zeros((n, oh, ow, w.shape[3] if depthwise else w.shape[0]))
    for i in range(oh):
        for j in range(ow):
            patch = xp[:, i * stride:i * stride + k, j * stride:j * stride + k, :]
            if depthwise:
                out[:, i, j, :] = (patch * w[0][None]).sum(axis=(1, 2))
            else:
                out[:, i, j, :] = np.einsum("nabc,oabc->no", patch, w)
    return out + bias


def np_resize_half_pixel(x, oh, ow):
    n, h, w, c = x.shape

    def weights(o, i):
        src = (np.arange(o) + 0.5) * (i / o) - 0.5
        lo = np.floor(src)
        frac = src - lo
        return np.clip(lo, 0, i - 1).astype(int), np.clip(lo + 1, 0, i - 1).astype(int), frac

    y0, y1, fy = weights(oh, h)
    x0, x1, fx = weights(ow, w)
    top = x[:, y0][:, :, x0] * (1 - fx)[None, None, :, None] + x[:, y0][:, :, x1] * fx[None, None, :, None]
    bot = x[:, y1][:, :, x0] * (1 - fx)[None, None, :, None] + x[:, y1][:, :, x1] * fx[None, None, :, None]
    return top * (1 - fy)[None, :, None, None] + bot * fy[None, :, None, None]


def test_same_padding_puts_the_extra_pixel_at_the_end():
    conv = load_converter()
    assert conv._same_pads(8, 4, 3, 2) == (0, 1)
    assert conv._same_pads(7, 4, 3, 2) == (1, 1)
    assert conv._same_pads(16, 16, 5, 1) == (2, 2)


def test_converted_graph_matches_tflite_semantics():
    rng = np.random.default_rng(0)
    w1 = rng.normal(0, 0.5, (4, 3, 3, 3)).astype(np.float16)
    b1 = rng.normal(0, 0.1, 4).astype(np.float32)
    w2 = rng.normal(0, 0.5, (1, 3, 3, 4)).astype(np.float32)
    b2 = rng.normal(0, 0.1, 4).astype(np.float32)
    w3 = rng.normal(0, 0.5, (1, 2, 2, 4)).astype(np.float32)
    b3 = np.array([0.1], np.float32)
    tt, op = tflite.TensorType, tflite.BuiltinOperator
    g = GraphBuilder()
    x = g.tensor("input", [1, 8, 8, 3])
    w1h = g.tensor("w1_f16", w1.shape, tt.FLOAT16, w1)
    w1f = g.tensor("w1", w1.shape)
    b1t = g.tensor("b1", [4], data=b1)
    c1 = g.tensor("conv", [1, 4, 4, 4])
    hs = g.tensor("hswish", [1, 4, 4, 4])
    w2t, b2t = g.tensor("w2", w2.shape, data=w2), g.tensor("b2", [4], data=b2)
    dw = g.tensor("dw", [1, 4, 4, 4])
    axes = g.tensor("axes", [2], tt.INT32, np.array([1, 2], np.int32))
    mean = g.tensor("mean", [1, 1, 1, 4])
    pool = g.tensor("pool", [1, 1, 1, 4])
    sig = g.tensor("sig", [1, 1, 1, 4])
    mul = g.tensor("mul", [1, 4, 4, 4])
    add = g.tensor("add", [1, 4, 4, 4])
    size = g.tensor("size", [2], tt.INT32, np.array([8, 8], np.int32))
    up = g.tensor("up", [1, 8, 8, 4])
    w3t, b3t = g.tensor("w3", w3.shape, data=w3), g.tensor("b3", [1], data=b3)
    out = g.tensor("out", [1, 16, 16, 1])
    g.op(op.DEQUANTIZE, [w1h], [w1f])
    g.op(op.CONV_2D, [x, w1f, b1t], [c1], tflite.BuiltinOptions.Conv2DOptions,
         conv_opts(2, tflite.ActivationFunctionType.RELU6))
    g.op(op.HARD_SWISH, [c1], [hs])
    g.op(op.DEPTHWISE_CONV_2D, [hs, w2t, b2t], [dw], tflite.BuiltinOptions.DepthwiseConv2DOptions, dw_opts)
    g.op(op.MEAN, [dw, axes], [mean], tflite.BuiltinOptions.ReducerOptions, mean_opts)

    def pool_opts(b):
        tflite.Pool2DOptionsStart(b)
        tflite.Pool2DOptionsAddPadding(b, tflite.Padding.VALID)
        tflite.Pool2DOptionsAddStrideW(b, 4)
        tflite.Pool2DOptionsAddStrideH(b, 4)
        tflite.Pool2DOptionsAddFilterWidth(b, 4)
        tflite.Pool2DOptionsAddFilterHeight(b, 4)
        return tflite.Pool2DOptionsEnd(b)

    g.op(op.AVERAGE_POOL_2D, [dw], [pool], tflite.BuiltinOptions.Pool2DOptions, pool_opts)
    g.op(op.LOGISTIC, [mean], [sig])
    g.op(op.MUL, [dw, sig], [mul])
    g.op(op.ADD, [mul, pool], [add], tflite.BuiltinOptions.AddOptions, add_opts)
    g.op(op.RESIZE_BILINEAR, [add, size], [up], tflite.BuiltinOptions.ResizeBilinearOptions, resize_opts)
    g.op(op.CUSTOM, [up, w3t, b3t], [out], custom="Convolution2DTransposeBias",
         custom_bytes=np.array([1, 2, 2], np.int32).tobytes())
    data = g.finish([x], [out])

    model = load_converter().convert_tflite(data, "tiny")
    sess = ort.InferenceSession(model.SerializeToString(), providers=["CPUExecutionProvider"])
    inp = rng.uniform(0, 1, (1, 8, 8, 3)).astype(np.float32)
    got = sess.run(None, {"input": inp})[0]

    r = np.clip(np_conv(inp.astype(np.float64), w1.astype(np.float64), b1, 2), 0, 6)
    r = r * np.clip(r + 3, 0, 6) / 6
    r = np_conv(r, w2, b2, 1, depthwise=True)
    s = 1 / (1 + np.exp(-r.mean(axis=(1, 2), keepdims=True)))
    r = np.maximum(r * s + r.mean(axis=(1, 2), keepdims=True), 0)
    r = np_resize_half_pixel(r, 8, 8)
    ref = np.zeros((1, 16, 16, 1))
    for a in range(2):
        for c in range(2):
            ref[:, a::2, c::2, 0] = np.einsum("nijc,c->nij", r, w3[0, a, c])
    ref += b3
    assert got.shape == (1, 16, 16, 1)
    np.testing.assert_allclose(got, ref, atol=1e-4, rtol=1e-4)


def test_unsupported_ops_are_named():
    g = GraphBuilder()
    x = g.tensor("x", [1, 4])
    y = g.tensor("y", [1, 4])
    g.op(tflite.BuiltinOperator.SOFTMAX, [x], [y])
    with pytest.raises(NotImplementedError, match="SOFTMAX"):
        load_converter().convert_tflite(g.finish([x], [y]))
