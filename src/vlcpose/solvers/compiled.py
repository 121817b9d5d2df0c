"""How the solvers' kernels are compiled: the floating-point flags every kernel of the
maximum-likelihood solver shares (`refinement`, `normal_equations`, `luminaire_starts`, `lockstep`).

Every kernel also divides under NumPy's error model (`error_model="numpy"`): a division by zero
gives an infinity or NaN, which the tests that follow it catch (`> 0.0`, `isfinite`), where
Python's model would raise; and a division that cannot raise is one the compiler can run in SIMD
lanes (`lockstep`).
"""

# Floating-point contraction and reassociation only: NaN and infinity keep their meaning.
FAST = {"contract", "reassoc", "arcp", "nsz"}
