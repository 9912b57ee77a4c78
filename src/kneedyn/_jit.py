"""The one Numba decorator kneedyn compiles its physics with.

``cache=True`` keeps compiled code between processes; ``error_model="numpy"`` lets a division
by zero give inf/nan (caught by the solvers' finiteness checks) instead of raising, which keeps
the hot loop free of Python exception checks. No ``fastmath``: results stay bit-reproducible.
"""

from numba import njit

jit = njit(cache=True, error_model="numpy")
