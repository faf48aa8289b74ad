"""Older machines, as far as environment variables make this CPU act as one (``docs/determinism.md``).

numpy dispatches its loops to the CPU's SIMD level when it loads, OpenBLAS picks its kernels and
glibc's libm its FMA variants by CPU, numba compiles for the CPU it runs on; each can be made to act as
an older CPU's would. The settings here combine them as three real machines do: one of 2013 (AVX2),
one of 2011 (AVX, no FMA) and one of 2009 (SSE4.2, numba compiling for the generic x86-64 CPU).
``tests/test_same_bytes.py`` runs the demo's steps under each; ``tests/test_recorder_recovery.py`` runs
its three-pause fleet as the AVX2 machine.
"""

from __future__ import annotations

import os
from pathlib import Path

SETTINGS_VARS = ("NPY_DISABLE_CPU_FEATURES", "OPENBLAS_CORETYPE", "GLIBC_TUNABLES", "NUMBA_CPU_NAME")
NO_FMA = "glibc.cpu.hwcaps=-AVX2,-FMA,-FMA4"


def cpu_flags() -> set[str]:
    cpuinfo = Path("/proc/cpuinfo")
    for line in cpuinfo.read_text().splitlines() if cpuinfo.is_file() else ():
        if line.startswith("flags"):
            return set(line.split(":", 1)[1].split())
    return set()


def numpy_from(group: str) -> str:
    """``NPY_DISABLE_CPU_FEATURES`` that turns off numpy's SIMD group ``group`` and every one above it."""
    from numpy._core._multiarray_umath import __cpu_dispatch__

    return " ".join(__cpu_dispatch__[list(__cpu_dispatch__).index(group) :])


def numpy_has(group: str) -> bool:
    from numpy._core._multiarray_umath import __cpu_features__

    return bool(__cpu_features__.get(group))


def clean_env(settings: dict[str, str]) -> dict[str, str]:
    """This process's environment without any CPU setting of its own, plus ``settings``."""
    env = {k: v for k, v in os.environ.items() if k not in SETTINGS_VARS}
    return {**env, **settings}


def avx2_machine() -> dict[str, str]:
    """A machine of 2013 (AVX2 and FMA, no AVX-512): numpy's loops at X86_V3 and OpenBLAS's Haswell
    kernels, as far as this CPU can act as one (empty where it is one already, or cannot be)."""
    settings = {"OPENBLAS_CORETYPE": "Haswell"} if "avx2" in cpu_flags() else {}
    if numpy_has("X86_V3") and numpy_has("X86_V4"):
        settings["NPY_DISABLE_CPU_FEATURES"] = numpy_from("X86_V4")
    return settings


def avx_machine() -> dict[str, str]:
    """A machine of 2011 (AVX, no AVX2, no FMA): numpy's loops at its baseline, OpenBLAS's Sandy Bridge
    kernels, glibc's libm without its FMA variants."""
    return {
        "NPY_DISABLE_CPU_FEATURES": numpy_from("X86_V3"),
        "OPENBLAS_CORETYPE": "Sandybridge",
        "GLIBC_TUNABLES": NO_FMA,
    }


def old_machine(cache: Path) -> dict[str, str]:
    """A machine of 2009 (SSE4.2, no AVX, no FMA), as far as numpy, OpenBLAS, glibc and numba go."""
    return {
        "NPY_DISABLE_CPU_FEATURES": numpy_from("X86_V3"),
        "OPENBLAS_CORETYPE": "Nehalem",
        "GLIBC_TUNABLES": NO_FMA,
        "NUMBA_CPU_NAME": "generic",
        "NUMBA_CACHE_DIR": str(cache),
    }
