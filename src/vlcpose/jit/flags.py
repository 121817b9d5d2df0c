"""How the package's kernels are compiled: the floating-point flags of the maximum-likelihood
solver's refinement (`refinement`, `normal_equations`, `lockstep`'s step, the starts' costs), and
the options of the small helpers every kernel calls.

Every kernel also divides under NumPy's error model (`error_model="numpy"`): a division by zero
gives an infinity or NaN, which the tests that follow it catch (`> 0.0`, `isfinite`), where
Python's model would raise; and a division that cannot raise is one the compiler can run in SIMD
lanes (`lockstep`).
"""

import sys

# Floating-point contraction and reassociation only: NaN and infinity keep their meaning.
FAST = {"contract", "reassoc", "arcp", "nsz"}

# A helper (`@njit(**INLINED)`) is compiled once for each signature and inlined by LLVM into
# every kernel that calls it (`forceinline`: LLVM's alwaysinline), so the kernels' loops still run
# in SIMD lanes with no call in them (`lockstep`). Numba's own inlining (`inline="always"`), used
# before, typed and lowered the helper again at every call site, and again inside every helper
# that inlined it, and made the batch step's compile and the build several times longer
# (docs/performance.md, "Behind the comments" 10).
#
# Every option is stated, none inherited: Numba compiles a helper for a signature once, with the
# unstated options of whichever kernel calls it first, and would give those to every other
# kernel, so that a kernel's speed and last bits depended on what ran before it.
#
# Without fast-math flags, but on the helpers that asked for them before (`INLINED_FAST`: the
# arithmetic of `refinement`, `normal_equations`, `lockstep`'s step and the starts' costs in
# `luminaire_starts`): the flags travel with a helper's instructions into each kernel that
# inlines it, and a kernel that another kernel calls (`luminaire_starts.block_starts` in
# `lockstep._solve_lanes`) runs in a process as whichever copy of it the process loaded first,
# its own or its caller's, each optimised on its own. With reassociation allowed everywhere the
# copies rounded differently, and a batch's results depended on whether the process had compiled
# the solver (tests/solvers/optim/test_lockstep.py; docs/performance.md, "Behind the comments" 11).
#
# Without Numba's reference counting (`_nrt=False`): a helper borrows the arrays its caller holds
# for the call, and counting them cost the batch solver's bookkeeping a good share of its time
# (`lockstep._solve_lanes`; docs/performance.md, "Behind the comments" 12). Safe only because such
# a helper returns no array and keeps none
# (`borrowing_array_returns`, run on everything the build compiles, checks every compiled
# signature); one that allocates or returns an array counts (`COUNTING`), and a kernel that does
# not count calls none that returns one (it would keep the reference it is given).
INLINED = dict(cache=True, forceinline=True, fastmath=False, error_model="numpy", _nrt=False)
INLINED_FAST = dict(INLINED, fastmath=FAST)
COUNTING = dict(INLINED, _nrt=True)


def _holds_array(numba_type) -> bool:
    if getattr(numba_type, "ndim", None) is not None and hasattr(numba_type, "layout"):
        return True
    return any(_holds_array(t) for t in getattr(numba_type, "types", ()))


def borrowing_array_returns(modules=None) -> list[str]:
    """The compiled signatures, as "module.function(signature) -> type", of the helpers compiled
    in this process without reference counting that return an array (or a tuple holding one):
    each is a bug, the caller counting a reference the helper never took (Numba refuses a new
    view returned on its own, not one in a tuple nor the argument itself). modules: the modules
    to search, by default every loaded module of this package."""
    if modules is None:
        modules = [m for name, m in sorted(sys.modules.items()) if name.split(".")[0] == __package__]
    found = []
    for module in modules:
        for name, value in sorted(vars(module).items()):
            options = getattr(value, "targetoptions", None)
            if options is None or options.get("_nrt", True) or getattr(value, "__module__", None) != module.__name__:
                continue
            for signature, result in value.overloads.items():
                if _holds_array(result.signature.return_type):
                    found.append(f"{module.__name__}.{name}{signature} -> {result.signature.return_type}")
    return found
