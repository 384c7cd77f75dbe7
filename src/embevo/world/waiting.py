"""What threads stepping one arena together wait with (`world.lanes`): compiled atomics on
a word of an int64 array, giving up the core, and sleeping at a word until another thread
wakes it.

A thread that only looks at a word, keeping its core, is quickest to see it change when
every thread has a core, and ruinous when one has none: on a busy machine the thread it
waits for may be waiting for that very core. So a waiting thread looks, then yields, then
sleeps (`lanes.meet`). Sleeping is a futex on Linux; elsewhere a sleeping thread yields
once and looks again.
"""

from __future__ import annotations

import platform
import sys

from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

FUTEX_CALLS = {"x86_64": 202, "aarch64": 98}
FUTEX = FUTEX_CALLS.get(platform.machine()) if sys.platform == "linux" else None
"""The futex system call's number here (None: no futex; a sleeping thread yields)."""
FUTEX_WAIT_PRIVATE, FUTEX_WAKE_PRIVATE = 128, 129
ALL_WAITERS = 2**31 - 1


def _word_pointer(context, builder, array_type, array, index):
    """A pointer to array[index]."""
    view = context.make_array(array_type)(context, builder, array)
    return cgutils.get_item_pointer(context, builder, array_type, view, [index])


@intrinsic
def atomic_add(typingctx, array, index, value):
    """Add `value` to array[index] at once for every thread; the value before."""
    signature = types.int64(array, types.intp, types.int64)

    def codegen(context, builder, sig, args):
        pointer = _word_pointer(context, builder, sig.args[0], args[0], args[1])
        return builder.atomic_rmw("add", pointer, args[2], "seq_cst")
    return signature, codegen


@intrinsic
def atomic_read(typingctx, array, index):
    """array[index] as every thread sees it now."""
    signature = types.int64(array, types.intp)

    def codegen(context, builder, sig, args):
        pointer = _word_pointer(context, builder, sig.args[0], args[0], args[1])
        return builder.load_atomic(pointer, "seq_cst", 8)
    return signature, codegen


def _yield_core(builder) -> None:
    """sched_yield()."""
    function = cgutils.get_or_insert_function(
        builder.module, ir.FunctionType(ir.IntType(32), []), "sched_yield")
    builder.call(function, [])


@intrinsic
def let_others_run(typingctx):
    """Give up the core to any other thread that waits for it (sched_yield)."""
    signature = types.void()

    def codegen(context, builder, sig, args):
        _yield_core(builder)
        return context.get_dummy_value()
    return signature, codegen


SLEEP_NS = 10_000_000
"""Longest a thread sleeps at a word before it looks again (ns): a wake-up lost by any
mistake costs this much time, never a hang."""


def _futex(builder, pointer, operation: int, value, timeout=None) -> None:
    """syscall(FUTEX, address, operation, value, timeout) on the low 32 bits of the 64-bit
    word at `pointer` (its first four bytes: every platform in FUTEX_CALLS is
    little-endian); `timeout` a pointer to a timespec, or none."""
    word = ir.IntType(64)
    function = cgutils.get_or_insert_function(
        builder.module, ir.FunctionType(word, [word], var_arg=True), "syscall")
    limit = ir.Constant(word, 0) if timeout is None else builder.ptrtoint(timeout, word)
    builder.call(function, [ir.Constant(word, FUTEX), builder.ptrtoint(pointer, word),
                            ir.Constant(word, operation), value, limit])


@intrinsic
def sleep_while(typingctx, array, index, value):
    """Sleep while array[index] holds `value` (compared in its low 32 bits), until
    `wake_all` at that word or for SLEEP_NS at most. A thread may wake early, so the
    caller looks again."""
    signature = types.void(array, types.intp, types.int64)

    def codegen(context, builder, sig, args):
        if FUTEX is None:
            _yield_core(builder)
            return context.get_dummy_value()
        pointer = _word_pointer(context, builder, sig.args[0], args[0], args[1])
        word = ir.IntType(64)
        low = builder.sext(builder.trunc(args[2], ir.IntType(32)), word)
        timespec = ir.LiteralStructType([word, word])
        timeout = cgutils.alloca_once(builder, timespec)
        builder.store(ir.Constant(timespec, [SLEEP_NS // 10**9, SLEEP_NS % 10**9]), timeout)
        _futex(builder, pointer, FUTEX_WAIT_PRIVATE, low, timeout)
        return context.get_dummy_value()
    return signature, codegen


@intrinsic
def wake_all(typingctx, array, index):
    """Wake every thread sleeping at array[index] (`sleep_while`)."""
    signature = types.void(array, types.intp)

    def codegen(context, builder, sig, args):
        if FUTEX is not None:
            pointer = _word_pointer(context, builder, sig.args[0], args[0], args[1])
            _futex(builder, pointer, FUTEX_WAKE_PRIVATE,
                   ir.Constant(ir.IntType(64), ALL_WAITERS))
        return context.get_dummy_value()
    return signature, codegen
