"""numpy's OpenBLAS runs the kernel OPENBLAS_CORETYPE asks for (`make test`'s second pass).

`make test` runs the numerically sensitive tests again with OPENBLAS_CORETYPE=Prescott, so that
a comparison which only holds for this machine's BLAS kernel fails here rather than elsewhere.
That proves something only if OpenBLAS takes the variable: it ignores a name it does not know
(it prints "Core not found") and a build without DYNAMIC_ARCH ignores it altogether.
"""

from __future__ import annotations

import ctypes
import os

import numpy as np
import pytest

#: Names OpenBLAS reports for the Prescott kernel. Builds that list their kernels (DYNAMIC_LIST,
#: as numpy's wheels) alias the older Intel names to Prescott's table and report the first alias
#: that matches: OPENBLAS_CORETYPE=Prescott then reads back as "Katmai".
PRESCOTT_NAMES = {"prescott", "katmai", "coppermine", "northwood", "banias", "athlon"}


def openblas_core_name() -> str | None:
    """The kernel numpy's OpenBLAS runs (its get_corename), or None when numpy's BLAS says none."""
    np.dot(np.ones(2), np.ones(2))  # BLAS loaded and initialised
    with open("/proc/self/maps") as maps:
        paths = {line.split()[-1] for line in maps if "openblas" in line.lower() and "/" in line}
    for path in sorted(paths):
        library = ctypes.CDLL(path)
        for symbol in ("scipy_openblas_get_corename64_", "scipy_openblas_get_corename",
                       "openblas_get_corename64_", "openblas_get_corename"):
            function = getattr(library, symbol, None)
            if function is not None:
                function.restype = ctypes.c_char_p
                return function().decode()
    return None


def test_openblas_runs_the_kernel_asked_for():
    """With OPENBLAS_CORETYPE set, numpy's OpenBLAS reports that kernel (Prescott's aliases count)."""
    wanted = os.environ.get("OPENBLAS_CORETYPE")
    if not os.path.exists("/proc/self/maps"):
        pytest.skip("no /proc/self/maps to find numpy's BLAS library in")
    name = openblas_core_name()
    if name is None:
        pytest.skip("numpy's BLAS is not an OpenBLAS that reports its kernel")
    if not wanted:
        pytest.skip(f"OPENBLAS_CORETYPE not set: OpenBLAS runs its own choice, {name}")
    accepted = PRESCOTT_NAMES if wanted.lower() == "prescott" else {wanted.lower()}
    assert name.lower() in accepted, f"OPENBLAS_CORETYPE={wanted} but numpy's OpenBLAS runs {name}"
