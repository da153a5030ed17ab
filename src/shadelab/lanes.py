"""Explicit SIMD lanes (LLVM vector IR) where LLVM does not vectorize by itself: plain Gouraud
colours from a triangle's planes, and the largest depth of a raster block.

A plain Gouraud pixel evaluates four planes of the pixel offset (u, v) from the triangle's first
vertex, each c + x u + y v: the perspective denominator d and the numerators of r, g and b; its
colour is (r, g, b) / d, clamped to [0, 1] for a final pixel.  LLVM does not vectorize that loop by
itself (each pixel may be another triangle), and as scalars it is bound by its ~30 floating-point
operations a pixel.  These intrinsics put the planes in lanes:

- color4: one pixel, the four planes in the four lanes of one vector;
- row8: eight pixels of one triangle (a block row it covers whole), one pixel a lane.

Each lane does the very IEEE operations of the scalar expressions, in their order (no fused
multiply-add, no reassociation), and the clamp is Numba's ``min(max(c, 0.0), 1.0)`` (a select on an
ordered compare), so the colours are the same bits as the scalar code (tests compare them).

Planes are read from row s of ``kept`` (slots, PLANES) float64, laid out as PLANES columns:
the first vertex's sub-pixel (ax, ay), then the four constant terms c (d, r, g, b), the four x
terms, the four y terms (keep_planes writes them).

block_max is the raster's per-block depth maximum (raster.kernels), as a tree of vector maxima.
"""
from __future__ import annotations

from . import _kernel_cache  # noqa: F401  (drops stale Numba caches first)

from llvmlite import ir
from numba import njit
from numba.core import cgutils, types
from numba.extending import intrinsic

from .conventions import HALF, SUBPIXEL

PLANES = 14                 # columns of a kept row
_C, _X, _Y = 2, 6, 10       # first column of the c, x and y terms
ROW = 8                     # pixels of row8


@njit(cache=True)    # not inline: see tiles._NOT_INLINED
def keep_planes(kept, s, pl, pa):
    """Row s of kept from raster.kernels.bary_planes pl and tiles._planes3 colour planes pa."""
    kept[s, 0], kept[s, 1] = pl[0], pl[1]
    kept[s, _C], kept[s, _C + 1], kept[s, _C + 2], kept[s, _C + 3] = pl[2], pa[0], pa[3], pa[6]
    kept[s, _X], kept[s, _X + 1], kept[s, _X + 2], kept[s, _X + 3] = pl[3], pa[1], pa[4], pa[7]
    kept[s, _Y], kept[s, _Y + 1], kept[s, _Y + 2], kept[s, _Y + 3] = pl[4], pa[2], pa[5], pa[8]


def _is_kept(kept) -> bool:
    return isinstance(kept, types.Array) and kept.ndim == 2 and kept.dtype == types.float64 and kept.layout == "C"


def _row_pointer(context, builder, aryty, ary, s):
    """Pointer to element (s, 0) of a C-contiguous 2-d float64 array."""
    a = context.make_array(aryty)(context, builder, ary)
    return builder.gep(a.data, [builder.mul(s, cgutils.unpack_tuple(builder, a.shape, 2)[1])])


def _splat(builder, x, n):
    """<n x type(x)> with every lane x."""
    vt = ir.VectorType(x.type, n)
    i32 = ir.IntType(32)
    v = builder.insert_element(ir.Constant(vt, ir.Undefined), x, ir.Constant(i32, 0))
    return builder.shuffle_vector(v, ir.Constant(vt, ir.Undefined), ir.Constant(ir.VectorType(i32, n), [0] * n))


def _clamped(builder, c, final):
    """min(max(c, 0.0), 1.0) per lane when final (Numba's min and max: a select on an ordered
    compare), else c."""
    zero, one = ir.Constant(c.type, [0.0] * c.type.count), ir.Constant(c.type, [1.0] * c.type.count)
    lo = builder.select(builder.fcmp_ordered(">", zero, c), zero, c)
    return builder.select(final, builder.select(builder.fcmp_ordered("<", one, lo), one, lo), c)


@intrinsic
def color4(typingctx, kept, s, u, v, final):
    """The colour (float32 r, g, b) at offset (u, v) of the planes in row s of kept: lanes
    (d, r, g, b) = c + x u + y v, then (r, g, b) * (1 / d), clamped when final."""
    if not _is_kept(kept):
        return None
    sig = types.UniTuple(types.float32, 3)(kept, types.int64, types.float64, types.float64, types.boolean)

    def codegen(context, builder, signature, args):
        row = _row_pointer(context, builder, signature.args[0], args[0], args[1])
        dt, i32 = ir.DoubleType(), ir.IntType(32)
        vt = ir.VectorType(dt, 4)

        def terms(col):
            p = builder.gep(row, [ir.Constant(ir.IntType(64), col)])
            return builder.load(builder.bitcast(p, vt.as_pointer()), align=8)
        acc = builder.fadd(terms(_C), builder.fmul(terms(_X), _splat(builder, args[2], 4)))
        acc = builder.fadd(acc, builder.fmul(terms(_Y), _splat(builder, args[3], 4)))
        r = builder.fdiv(ir.Constant(dt, 1.0), builder.extract_element(acc, ir.Constant(i32, 0)))
        c = _clamped(builder, builder.fmul(acc, _splat(builder, r, 4)), args[4])
        f = builder.fptrunc(c, ir.VectorType(ir.FloatType(), 4))
        return context.make_tuple(builder, signature.return_type,
                                  [builder.extract_element(f, ir.Constant(i32, k)) for k in (1, 2, 3)])
    return sig, codegen


@intrinsic
def row8(typingctx, kept, s, x0, y, final, color_px, pixel):
    """Pixels (x0 .. x0 + 7, y) of the planes in row s of kept, written as float32 r, g, b to the
    raveled colour buffer color_px from pixel number ``pixel`` (y * width + x0) on: lane i is pixel
    x0 + i, u = (x0 + i) * SUBPIXEL + HALF - ax and v = y * SUBPIXEL + HALF - ay as in the scalar
    code (integers, then float64)."""
    if not (_is_kept(kept) and isinstance(color_px, types.Array) and color_px.ndim == 1
            and color_px.dtype == types.float32 and color_px.layout == "C"):
        return None
    sig = types.void(kept, types.int64, types.int64, types.int64, types.boolean, color_px, types.int64)

    def codegen(context, builder, signature, args):
        row = _row_pointer(context, builder, signature.args[0], args[0], args[1])
        dt, ft, i64, i32 = ir.DoubleType(), ir.FloatType(), ir.IntType(64), ir.IntType(32)
        n = ROW
        vt, it = ir.VectorType(dt, n), ir.VectorType(i64, n)

        def col(c):
            return builder.load(builder.gep(row, [ir.Constant(i64, c)]))
        xs = builder.add(_splat(builder, args[2], n), ir.Constant(it, list(range(n))))
        px = builder.add(builder.mul(xs, ir.Constant(it, [SUBPIXEL] * n)), ir.Constant(it, [HALF] * n))
        u = builder.fsub(builder.sitofp(px, vt), _splat(builder, col(0), n))
        py = builder.add(builder.mul(args[3], ir.Constant(i64, SUBPIXEL)), ir.Constant(i64, HALF))
        v = builder.fsub(builder.sitofp(py, dt), col(1))

        def plane(k):          # (c + x u) + (y v), as the scalar code's c + x * u + y * v
            acc = builder.fadd(_splat(builder, col(_C + k), n), builder.fmul(_splat(builder, col(_X + k), n), u))
            return builder.fadd(acc, _splat(builder, builder.fmul(col(_Y + k), v), n))
        r = builder.fdiv(ir.Constant(vt, [1.0] * n), plane(0))
        rgb = [builder.fptrunc(_clamped(builder, builder.fmul(plane(k), r), args[4]), ir.VectorType(ft, n))
               for k in (1, 2, 3)]
        # interleave to r0 g0 b0 r1 g1 b1 ... and store the 3 * n floats at once
        rg = builder.shuffle_vector(rgb[0], rgb[1], ir.Constant(ir.VectorType(i32, 2 * n), list(range(2 * n))))
        b = builder.shuffle_vector(rgb[2], ir.Constant(rgb[2].type, ir.Undefined),
                                   ir.Constant(ir.VectorType(i32, 2 * n), list(range(n)) + [n] * n))
        mask = [m for i in range(n) for m in (i, n + i, 2 * n + i)]
        out = builder.shuffle_vector(rg, b, ir.Constant(ir.VectorType(i32, 3 * n), mask))
        buf = context.make_array(signature.args[5])(context, builder, args[5])
        at = builder.gep(buf.data, [builder.mul(args[6], ir.Constant(i64, 3))])
        builder.store(out, builder.bitcast(at, out.type.as_pointer()), align=4)
        return context.get_dummy_value()
    return sig, codegen


@intrinsic
def block_max(typingctx, depth, blk, n):
    """The largest of depth[blk:blk + n] (float64, never NaN; n a constant power of two, at least 8),
    as a tree of vector maxima.  The loop it replaces was a chain of n - 1 dependent scalar maxima:
    LLVM did not reassociate it even with fast-math flags (~4 % of a 1024x1024 bunny frame)."""
    if not (isinstance(depth, types.Array) and depth.ndim == 1 and depth.dtype == types.float64
            and depth.layout == "C" and isinstance(n, types.IntegerLiteral)
            and n.literal_value >= 8 and n.literal_value & (n.literal_value - 1) == 0):
        return None
    lanes = n.literal_value
    sig = types.float64(depth, blk, n)

    def codegen(context, builder, signature, args):
        a = context.make_array(signature.args[0])(context, builder, args[0])
        i32 = ir.IntType(32)
        start = context.cast(builder, args[1], signature.args[1], types.uint64)
        vt = ir.VectorType(ir.DoubleType(), lanes)
        v = builder.load(builder.bitcast(builder.gep(a.data, [start]), vt.as_pointer()), align=8)
        width = lanes
        while width > 1:            # halves: max(lo, hi) lane by lane (select on ogt: one vmaxpd)
            width //= 2
            lo = builder.shuffle_vector(v, v, ir.Constant(ir.VectorType(i32, width), list(range(width))))
            hi = builder.shuffle_vector(v, v, ir.Constant(ir.VectorType(i32, width), list(range(width, 2 * width))))
            v = builder.select(builder.fcmp_ordered(">", lo, hi), lo, hi)
        return builder.extract_element(v, ir.Constant(i32, 0))
    return sig, codegen
