"""The demo's computations in one process, hashed: ``python tests/demo_steps.py [--ticks N] [--scan]``.

The world of ``configs/demo.yaml`` (built as the simulator builds it, from the run seed's streams)
drives one brain per robot as the nodes do: each steps on its own sense frame and its teammates' shares
of the previous tick, and the world integrates their commands. Every value that would go on the wire
(the scans, odometry and fiducials, the truth, each brain's command, share, cloud and metrics) goes
into one SHA-256, printed as ``digest <hex>``. No zenoh, no processes: a few seconds for the demo's
first 40 s, so ``tests/test_same_bytes.py`` can run it under every CPU setting it tests. Before the
digest it prints what the process's CPU settings came to, so the test can tell that a setting took
effect: ``simd`` (numpy's highest SIMD group in use), ``blas`` (OpenBLAS's kernel family), ``libm`` (a
fingerprint of glibc's results, which its FMA variants change) and ``numba`` (the CPU numba compiles
for). With ``--scan`` (kernels compiled in this process, i.e. a fresh ``NUMBA_CACHE_DIR``: numba keeps
no code to read for a kernel it loads from its cache) it also prints ``calls`` (every function outside
numba's runtime that a compiled kernel calls), ``fastmath`` (instructions with fast-math flags) and
``kernels`` (how many were read).
"""

from __future__ import annotations

import argparse
import hashlib
import math
import struct
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from controller.brain import Brain, Detection, Observation, SensorGeometry, ShareOut, Teammate  # noqa: E402
from controller.params import BrainParams  # noqa: E402
from fleet.config import load_config  # noqa: E402
from fleet.maps import free_space, load_map, planning_grid, resolve  # noqa: E402
from fleet.seeds import RngPurpose, rng_for  # noqa: E402
from simserver.build import build_world  # noqa: E402

DEMO = ROOT / "configs" / "demo.yaml"


def simd_level() -> str:
    """The highest numpy SIMD group this process dispatches to (as ``NPY_DISABLE_CPU_FEATURES`` left
    it), e.g. ``AVX512_ICL``, ``X86_V3`` or ``baseline``."""
    from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__

    on = [f for f in __cpu_dispatch__ if __cpu_features__.get(f)]
    return on[-1] if on else "baseline"


def blas_core() -> str:
    """OpenBLAS's kernel family as it chose it for this CPU (``OPENBLAS_CORETYPE`` overrides), or
    ``unknown`` when numpy's OpenBLAS does not say."""
    import ctypes

    for lib in sorted((Path(np.__file__).parent.parent / "numpy.libs").glob("libscipy_openblas*.so")):
        for name in (
            "scipy_openblas_get_corename64_",
            "scipy_openblas_get_corename",
            "openblas_get_corename",
        ):
            fn = getattr(ctypes.CDLL(str(lib)), name, None)
            if fn is not None:
                fn.restype = ctypes.c_char_p
                return str(fn().decode())
    return "unknown"


def libm_fingerprint() -> str:
    """A hash of libm's sin, exp, log and atan2 on 20,000 arguments: glibc's FMA variants change it."""
    rng = np.random.default_rng(0)
    x = rng.uniform(-20.0, 20.0, 20_000).tolist()
    out = [(math.sin(v), math.exp(v), math.log(abs(v)), math.atan2(v, 1.5)) for v in x]
    return hashlib.sha256(repr(out).encode()).hexdigest()[:16]


# LLVM's math intrinsics that lower to libm calls or to fused operations (sqrt, fabs, floor ... are exact)
INEXACT_INTRINSICS = {
    *("sin", "cos", "tan", "asin", "acos", "atan", "atan2", "sinh", "cosh", "tanh"),
    *("exp", "exp2", "exp10", "log", "log2", "log10", "pow", "powi", "fma", "fmuladd"),
}


def scan_kernels() -> tuple[set[str], int, int]:
    """(the functions outside numba's runtime that compiled kernels call, how many fast-math
    instructions they hold, how many kernels were read), over every numba kernel of the project's
    modules compiled in this process."""
    import re
    import warnings

    import numba

    calls: set[str] = set()
    fast = 0
    kernels = 0
    runtime = ("Py", "_Py", "NRT_", "numba_", "_ZN", "llvm.")
    for mod in list(sys.modules.values()):
        if not getattr(mod, "__name__", "").startswith(("fleet.", "controller.", "simserver.")):
            continue
        for d in vars(mod).values():
            if not isinstance(d, numba.core.dispatcher.Dispatcher):
                continue
            for sig in d.signatures:
                with warnings.catch_warnings():
                    warnings.simplefilter("error")  # numba warns instead of reading a cached kernel
                    ir = d.inspect_llvm(sig)
                kernels += 1
                fast += len(
                    re.findall(r"= f(?:add|sub|mul|div|rem|neg|cmp) (?:fast|reassoc|contract|afn|arcp)", ir)
                )
                for name in re.findall(r"declare [^@]*@\"?([\w.$]+)", ir):
                    inexact = name.startswith("llvm.") and name.split(".")[1] in INEXACT_INTRINSICS
                    if inexact or not name.startswith(runtime):
                        calls.add(name)
    return calls, fast, kernels


class _Hash:
    def __init__(self) -> None:
        self.h = hashlib.sha256()

    def floats(self, *values: float) -> None:
        self.h.update(struct.pack(f"<{len(values)}d", *values))

    def array(self, a: np.ndarray) -> None:
        self.h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())

    def text(self, s: str) -> None:
        self.h.update(s.encode())


def run(ticks: int) -> str:
    """The digest of the demo's first ``ticks`` ticks (see the module docstring)."""
    cfg = load_config(DEMO)
    info = resolve(load_map(cfg.map_path), cfg.map.exterior, cfg.map.unknown)
    world = build_world(
        cfg,
        info.grid,
        rng_for(cfg.sim.seed, RngPurpose.SIM_WORLD),
        rng_for(cfg.sim.seed, RngPurpose.SIM_STARTS),
    )
    grid = planning_grid(info.grid, cfg.map.cell_m, cfg.map.min_obstacle_px)
    ids = [r.id for r in cfg.robots]
    fid = cfg.sensors.fiducial
    brains: dict[str, Brain] = {}
    shares: dict[str, ShareOut] = {}
    h = _Hash()
    for tick in range(ticks):
        truth = world.truth()
        h.text(repr(truth))
        results = {}
        for s in world.sense():
            h.array(s.ranges_m)
            h.floats(s.odom.x_m, s.odom.y_m, s.odom.theta_rad)
            h.text(repr((s.fiducials, s.stalled)))
            if s.robot_id not in brains:
                sensors = SensorGeometry(
                    world.laser.angle_min_rad,
                    world.laser.angle_increment_rad,
                    world.laser.range_max_m,
                    math.radians(fid.fov_deg),
                    fid.range_max_m,
                )
                free = free_space(grid, np.array([[s.odom.x_m, s.odom.y_m]]))
                index = ids.index(s.robot_id)
                brains[s.robot_id] = Brain(
                    grid,
                    free,
                    BrainParams.from_config(cfg, s.robot_id),
                    sensors,
                    rng_for(cfg.sim.seed, RngPurpose.CONTROLLER, index),
                    sight_grid=info.grid,
                )
            obs = Observation(
                tick=tick,
                dt_s=cfg.sim.dt_s,
                x_m=s.odom.x_m,
                y_m=s.odom.y_m,
                theta_rad=s.odom.theta_rad,
                scan_ranges_m=np.asarray(s.ranges_m, dtype=np.float64),
                detections=tuple(
                    Detection(f.fiducial_id, f.range_m, f.bearing_rad, f.heading_rad) for f in s.fiducials
                ),
            )
            mates = [
                Teammate(
                    rid,
                    sh.x_m,
                    sh.y_m,
                    sh.theta_rad,
                    math.radians(fid.fov_deg),
                    fid.range_max_m,
                    1.0,
                    sh.target_xy,
                    None if sh.particles_xy is None else sh.particles_xy.astype(np.float64),
                )
                for rid, sh in shares.items()
                if rid != s.robot_id
            ]
            r = brains[s.robot_id].step(obs, mates)
            results[s.robot_id] = r
            h.floats(r.linear_mps, r.angular_radps, r.share.x_m, r.share.y_m, r.share.theta_rad)
            h.text(repr((r.share.target_xy, r.metrics, r.events)))
            if r.share.particles_xy is not None:
                h.array(r.share.particles_xy)
            h.array(r.cloud_xy)
        shares = {rid: r.share for rid, r in results.items()}
        world.step({rid: (r.linear_mps, r.angular_radps) for rid, r in results.items()})
    return h.h.hexdigest()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--ticks", type=int, default=400, help="ticks of 0.1 s (default 400: the demo's first 40 s)"
    )
    ap.add_argument("--scan", action="store_true", help="also read the compiled kernels (see the docstring)")
    args = ap.parse_args()
    import numba

    print("simd", simd_level())
    print("blas", blas_core())
    print("libm", libm_fingerprint())
    print("numba", getattr(numba.config, "CPU_NAME", None) or "host")
    digest = run(args.ticks)
    if args.scan:
        calls, fast, kernels = scan_kernels()
        print("calls", " ".join(sorted(calls)) or "-")
        print("fastmath", fast)
        print("kernels", kernels)
    print("digest", digest)
    return 0


if __name__ == "__main__":
    sys.exit(main())
