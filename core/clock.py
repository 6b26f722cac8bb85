"""``monotonic()``: time.perf_counter() inside numba kernels without leaving nopython mode.

An ``objmode`` block that calls ``time.perf_counter`` is compiled when it first runs in each
process and never cached (a quarter to half a second of every start). This intrinsic calls
libc's ``clock_gettime(CLOCK_MONOTONIC)``, the clock ``time.perf_counter`` reads on Linux, by
symbol name, so a kernel using it is cached like any other."""

from __future__ import annotations

import sys
import time

from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic

#: the clock id of CLOCK_MONOTONIC on Linux
CLOCK_MONOTONIC = 1


@intrinsic
def _monotonic_seconds(typingctx):  # noqa: ARG001 - numba's intrinsic signature
    def codegen(context, builder, signature, args):
        i64 = ir.IntType(64)
        timespec = ir.LiteralStructType([i64, i64])
        fnty = ir.FunctionType(ir.IntType(32), [ir.IntType(32), timespec.as_pointer()])
        fn = cgutils.get_or_insert_function(builder.module, fnty, "clock_gettime")
        ts = cgutils.alloca_once(builder, timespec)
        builder.call(fn, [ir.Constant(ir.IntType(32), CLOCK_MONOTONIC), ts])
        sec = builder.sitofp(builder.load(cgutils.gep_inbounds(builder, ts, 0, 0)), ir.DoubleType())
        nsec = builder.sitofp(builder.load(cgutils.gep_inbounds(builder, ts, 0, 1)), ir.DoubleType())
        return builder.fadd(sec, builder.fmul(nsec, ir.Constant(ir.DoubleType(), 1e-9)))

    return types.float64(), codegen


@njit(cache=True, nogil=True)
def monotonic() -> float:
    """Seconds on the clock of ``time.perf_counter()`` (Linux), callable from kernels."""
    return _monotonic_seconds()


def check_clock() -> bool:
    """True when ``monotonic()`` agrees with ``time.perf_counter()`` to a millisecond."""
    if not sys.platform.startswith("linux"):
        return False
    before = time.perf_counter()
    now = monotonic()
    return before - 1e-3 <= now <= time.perf_counter() + 1e-3
