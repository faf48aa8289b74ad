"""Same bytes on every machine: the wire does not depend on the CPU (``docs/architecture.md``).

A CPU decides more of a run than its speed: numpy dispatches its loops to the CPU's SIMD level when it
loads, numba compiles for the CPU it runs on, OpenBLAS picks its kernels and glibc's libm its FMA
variants by CPU. Each can be made to act as an older CPU's would by an environment variable
(``tests/machines.py``). The settings are combined as three real machines combine them: one of 2013
(AVX2), one of 2011 (AVX, no FMA) and one of 2009 (SSE4.2, numba compiling for the generic x86-64
CPU). Under each, the demo's computations (``tests/demo_steps.py``: the demo's first 40 s, every
brain and the world in one process, a few seconds) give the digest they give under none. Each
setting is checked to take effect (the SIMD level numpy reports, OpenBLAS's kernel family, libm's
results, numba's target CPU); a machine that fails says which settings to try one by one. numba
compiling for the generic CPU into an empty cache also shows what every compiled kernel calls: no
libm function but sqrt and hypot (exact, or not multi-versioned by CPU), and no fast-math
instruction.

The integration tests run real fleets (``fleet run``): README.md's summary of ``make run`` is the one
the code gives here, and the demo's first 20 s as a machine of 2009 would run it (numba's kernels
compiled for the generic CPU into the cache the unit tests filled) give the digest docs/two-machines.md
quotes for its 20 s run (the first sighting, at 32.9 s, is in the 40 s the in-process steps above
cover). The same 20 s as an AVX2 machine runs them is ``tests/test_recorder_recovery.py``'s
three-pause run: one fleet for both.
"""

from __future__ import annotations

import platform
import re
import subprocess
import sys
from pathlib import Path

import pytest
from machines import avx2_machine, avx_machine, clean_env, cpu_flags, old_machine

ROOT = Path(__file__).resolve().parents[1]
DEMO = ROOT / "configs" / "demo.yaml"

pytestmark = pytest.mark.skipif(
    platform.machine() not in ("x86_64", "AMD64") or not sys.platform.startswith("linux"),
    reason="the settings are x86-64 Linux's (numpy's x86 groups, OpenBLAS's x86 kernels, glibc's tunables)",
)


def demo_steps(settings: dict[str, str], *, scan: bool = False) -> dict[str, str]:
    """``tests/demo_steps.py``'s report (``simd``, ``blas``, ``libm``, ``numba``, ``digest``, ...) under
    the settings."""
    proc = subprocess.run(
        [sys.executable, str(ROOT / "tests" / "demo_steps.py"), *(["--scan"] if scan else [])],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=ROOT,
        env=clean_env(settings),
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    return dict(line.split(" ", 1) for line in proc.stdout.splitlines() if " " in line)


@pytest.fixture(scope="module")
def native() -> dict[str, str]:
    return demo_steps({})


@pytest.fixture(scope="module")
def generic_cache(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, str]]:
    """An empty numba cache that numba fills compiling for the generic x86-64 CPU, and the report of
    that run, made as a machine of 2009 runs it (:func:`old_machine`) and read with ``--scan``: every
    kernel is compiled in it."""
    cache = tmp_path_factory.mktemp("numba-generic")
    return cache, demo_steps(old_machine(cache), scan=True)


def assert_took_effect(settings: dict[str, str], native: dict[str, str], got: dict[str, str]) -> None:
    """Each setting changed what it sets: numpy's SIMD level, OpenBLAS's kernels, libm's results."""
    if "NPY_DISABLE_CPU_FEATURES" in settings:
        level = "X86_V3" if settings["NPY_DISABLE_CPU_FEATURES"].startswith("X86_V4") else "baseline"
        assert got["simd"] == level, (got["simd"], level)
    if "OPENBLAS_CORETYPE" in settings and native["blas"] != "unknown":
        assert got["blas"] == settings["OPENBLAS_CORETYPE"]
    if "GLIBC_TUNABLES" in settings and "fma" in cpu_flags():
        assert got["libm"] != native["libm"], "the tunable did not reach glibc's libm"


def test_an_avx2_machine_gives_the_same_steps(native):
    settings = avx2_machine()
    if not settings:
        pytest.skip("this CPU runs as an AVX2 machine already, or cannot act as one")
    got = demo_steps(settings)
    assert_took_effect(settings, native, got)
    assert got["digest"] == native["digest"]


def test_an_avx_machine_without_fma_gives_the_same_steps(native):
    if native["simd"] == "baseline" or "avx" not in cpu_flags():
        pytest.skip(f"numpy runs at {native['simd']} here, or this CPU cannot run OpenBLAS's AVX kernels")
    settings = avx_machine()
    got = demo_steps(settings)
    assert_took_effect(settings, native, got)
    assert got["digest"] == native["digest"]


def test_a_machine_of_2009_gives_the_same_steps(native, generic_cache):
    """numba compiles for the generic x86-64 CPU into the empty cache, numpy runs at its baseline,
    OpenBLAS its Nehalem kernels and libm has no FMA: the same digest."""
    cache, got = generic_cache
    assert got["numba"] == "generic"
    assert any(cache.rglob("*.nbi")), "the kernels were not compiled into the empty cache"
    if native["simd"] != "baseline" and "sse4_2" in cpu_flags():
        assert_took_effect(old_machine(cache), native, got)
    assert got["digest"] == native["digest"]


def test_no_compiled_kernel_calls_a_cpu_dependent_function(generic_cache):
    _, got = generic_cache
    assert int(got["kernels"]) > 50  # every kernel of a brain step and a world tick
    assert set(got["calls"].split()) <= {"sqrt", "hypot", "-"}, got["calls"]
    assert got["fastmath"] == "0"


# --------------------------------------------------------------------------------------------------
# Real fleets


def fleet_digest(tmp_path: Path, settings: dict[str, str], *sets: str) -> str:
    """The wire digest ``fleet run configs/demo.yaml --set ...`` prints under the settings."""
    logs = tmp_path / f"logs-{len(list(tmp_path.glob('logs-*')))}"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "fleet.tools",
            "run",
            str(DEMO),
            "--no-progress",
            "--set",
            f"logging.dir={logs}",
        ]
        + [a for s in sets for a in ("--set", s)],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=ROOT,
        env=clean_env(settings),
    )
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-3000:]
    found = re.search(r"wire digest\s+([0-9a-f]{64})", proc.stdout)
    assert found, proc.stdout
    missed = re.search(r"missed commands\s+(\d+)", proc.stdout)
    assert missed and missed.group(1) == "0", proc.stdout
    return found.group(1)


def quoted_digest(doc: Path) -> str:
    """The digest of the ``wire digest`` line of a summary a document quotes (exactly one)."""
    found = re.findall(r"^\s*wire digest\s+([0-9a-f]{64})\s*$", doc.read_text(), re.MULTILINE)
    assert len(found) == 1, f"{doc}: {len(found)} wire digest lines"
    return found[0]


TWO_MACHINES = ROOT / "docs" / "two-machines.md"  # its 20 s demo's digest


@pytest.mark.integration
def test_a_fleet_as_an_old_machine_runs_it_gives_the_same_wire(tmp_path, generic_cache):
    cache, _ = generic_cache  # every kernel compiled for the generic x86-64 CPU (what is missing compiles)
    assert fleet_digest(tmp_path, old_machine(cache), "sim.duration_s=20") == quoted_digest(TWO_MACHINES)


@pytest.mark.integration
def test_the_digest_the_readme_quotes_is_the_one_the_demo_gives(tmp_path):
    """``make run``'s digest. The 20 s one docs/two-machines.md quotes is what the fleet above gives as a
    machine of 2009, and what the demo's first 20 s give as an AVX2 machine with the recorder paused
    three times (tests/test_recorder_recovery.py)."""
    assert fleet_digest(tmp_path, {}) == quoted_digest(ROOT / "README.md")
