"""fleet.grid loads numba's array library without its BLAS probe (scipy.linalg, ~0.28 s of CPU a
process), and leaves scipy.linalg importable and numba's BLAS alone in a process that loaded it first;
it loads a cached kernel without installing numba's compiler registries, and a kernel that is not
cached still compiles after such a load.

Each case is a fresh interpreter: what is imported is process-wide.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def run(code: str) -> list[str]:
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=ROOT, check=True
    )
    return proc.stdout.split()


KERNEL = """
import numpy as np
blocked = np.zeros((6, 6), bool)
blocked[2, :5] = True
d = grid.flood_fill(blocked, (0, 0))
print(int(d[3, 0]))
"""


def test_a_kernel_runs_without_scipy_linalg_and_it_still_imports_after():
    out = run(
        "import sys\nfrom fleet import grid\n"
        + KERNEL
        + "print('scipy.linalg' in sys.modules)\n"
        + "from numba.np import arraymath\nprint(arraymath._HAVE_BLAS)\n"
        + "import numpy as np, scipy.linalg\nprint(float(scipy.linalg.det(np.eye(3))))\n"
    )
    # 4-connected, around the wall's open end: 1 up, 5 right, 2 up through the gap, 5 left back = 13
    assert out == ["13", "False", "False", "1.0"]


def test_a_process_that_loaded_scipy_linalg_first_keeps_numbas_blas():
    out = run(
        "import scipy.linalg\nfrom fleet import grid\n"
        + KERNEL
        + "from numba.np import arraymath\nprint(arraymath._HAVE_BLAS)\n"
    )
    assert out == ["13", "True"]


def test_a_cached_kernel_loads_without_the_compiler_and_a_new_one_still_compiles():
    run("from fleet import grid\n" + KERNEL)  # the kernel is in numba's cache from here on
    out = run(
        "import sys\nfrom fleet import grid\n"
        + KERNEL
        + "print('numba.typed.typeddict' in sys.modules)\n"
        + "import numba\n"
        + "@numba.njit\n"
        + "def fresh(x):\n    return np.zeros(3).sum() + x.sum() * 2\n"
        + "print(fresh(np.arange(4.0)))\n"
        + "print('numba.typed.typeddict' in sys.modules)\n"
    )
    # the registries (numba.typed among them) are installed by the compile, not by the cache load
    assert out == ["13", "False", "12.0", "True"]
