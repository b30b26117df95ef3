"""torch's CPU float32 kernels as ONNX graphs, for ``mrpm export --format onnx``.

onnxruntime's kernels round otherwise than torch's, and the actors amplify such
differences (``net.rel_pos_scale`` 30 on the inputs, a velocity command's gain, 30 in the
3v5 preset, on the actions). The exporter's translation of these ops is replaced
(``TRANSLATIONS``) by graphs that round as torch does:

- ``sigmoid``: torch's vectorised CPU kernel, 1 / (1 + exp(-x)) with SLEEF's ``expf_u10``
  (its range reduction and polynomial, with fused multiply-adds as torch's AVX-512 build
  runs them), every float32 rounding of it kept. A fused multiply-add is
  done in float64 (the product of two float32 values is exact there) and rounded to
  float32. onnxruntime's own Sigmoid is up to 3 units in the last place from torch's.
- ``hypot``: correctly rounded, as torch's is: in float64, rounded once to float32.

Both agree with torch bit for bit on 2^16 values (``tests/test_export.py``). Not matched:
the matrix products' summation order (onnxruntime's MLAS against torch's BLAS), and the
few values at the end of a tensor that torch's kernel computes with the C library's
``expf`` rather than in vector registers.
"""

from __future__ import annotations

import onnx
import torch
from onnxscript import opset18 as op

DOUBLE, FLOAT = onnx.TensorProto.DOUBLE, onnx.TensorProto.FLOAT

# SLEEF's expf_u10 (sleefsimdsp.c): 1 / ln 2, ln 2 in two parts, the polynomial's coefficients
R_LN2 = 1.442695040888963407359924681001892137426645954152985934135449406931
L2U, L2L = 0.693145751953125, 1.428606765330187045e-06
POLY = (0.000198527617612853646278381, 0.00139304355252534151077271,
        0.00833336077630519866943359, 0.0416664853692054748535156,
        0.166666671633720397949219, 0.5)


def _const(value: float):
    """A float64 constant holding ``value`` rounded to float32."""
    as_float = float(torch.tensor(value, dtype=torch.float32))
    return op.Constant(value=onnx.helper.make_tensor("c", DOUBLE, [], [as_float]))


def _f32(v):
    """A float64 value rounded to float32, kept as float64."""
    return op.Cast(op.Cast(v, to=FLOAT), to=DOUBLE)


def _fma(a, b, c):
    """float32 fma(a, b, c) on float64 values that hold float32 ones."""
    return _f32(op.Add(op.Mul(a, b), c))


def _expf(d):
    """SLEEF's expf_u10 of float32 values held as float64, as float64 holding float32."""
    q = op.Round(_f32(op.Mul(d, _const(R_LN2))))  # rint, ties to even
    s = _fma(q, _const(-L2U), d)
    s = _fma(q, _const(-L2L), s)
    u = _const(POLY[0])
    for c in POLY[1:]:
        u = _fma(u, s, _const(c))
    u = _f32(op.Add(_const(1.0), _fma(_f32(op.Mul(s, s)), u, s)))
    u = _f32(op.Mul(u, op.Pow(_const(2.0), q)))  # ldexp(u, q)
    u = op.Where(op.Less(d, _const(-104.0)), _const(0.0), u)
    return op.Where(op.Less(_const(100.0), d), _const(float("inf")), u)


def sigmoid(x):
    """aten.sigmoid as torch's CPU kernel computes it on float32 ``x``."""
    e = _expf(op.Neg(op.Cast(x, to=DOUBLE)))
    return op.Cast(op.Div(_const(1.0), _f32(op.Add(_const(1.0), e))), to=FLOAT)


def hypot(x, y):
    """aten.hypot of float32 ``x`` and ``y``, correctly rounded."""
    x, y = op.Cast(x, to=DOUBLE), op.Cast(y, to=DOUBLE)
    return op.Cast(op.Sqrt(op.Add(op.Mul(x, x), op.Mul(y, y))), to=FLOAT)


TRANSLATIONS = {torch.ops.aten.sigmoid.default: sigmoid, torch.ops.aten.hypot.default: hypot}
