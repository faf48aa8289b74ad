"""The controller benchmark (``python -m controller.bench``): the documented JSON and its table."""

from __future__ import annotations

import json

import numpy as np

from controller.bench import bench_controller, default_cases, format_table
from fleet.grid import Grid


def test_bench_json_has_the_documented_keys_and_cases():
    b = np.zeros((40, 60), dtype=bool)
    b[0, :] = b[-1, :] = True
    b[:, 0] = b[:, -1] = True
    g = Grid(b, 0.15)
    out = bench_controller(g, (1, 2), (200,), reps=5, rng=np.random.default_rng(1), map_name="box", warmup=2)
    assert json.loads(json.dumps(out)) == out  # plain JSON
    assert list(out) == ["controller"]
    c = out["controller"]
    assert c["map"] == "box" and c["cells"] == 2400 and c["clock"] == "wall"
    assert [(k["robots"], k["particles"]) for k in c["cases"]] == [(1, 200), (2, 200)]
    for k in c["cases"]:
        assert set(k) == {"robots", "particles", "targets", "median_ms", "p95_ms"}
        assert all(isinstance(k[f], float) for f in ("median_ms", "p95_ms"))
    cpu = bench_controller(g, (1,), (200,), reps=3, rng=np.random.default_rng(1), warmup=1, cpu=True)
    assert cpu["controller"]["clock"] == "cpu" and cpu["controller"]["cases"][0]["median_ms"] >= 0
    table = format_table(out).splitlines()
    assert table[0] == "map box, 2400 cells"
    assert [line.split("|")[1:3] for line in table[4:]] == [[" 1 ", " 200 "], [" 2 ", " 200 "]]
    # the default subset leaves out the largest products
    cases = default_cases((1, 2, 4, 8, 16), (1000, 4000, 16000, 64000))
    assert (4, 64000) in cases and (8, 64000) not in cases and (16, 16000) in cases and len(cases) == 18


def test_bench_with_mcl_times_both_steps_side_by_side():
    b = np.zeros((40, 60), dtype=bool)
    b[0, :] = b[-1, :] = True
    b[:, 0] = b[:, -1] = True
    b[10:20, 20:24] = True
    g = Grid(b, 0.15)
    out = bench_controller(g, (1,), (200,), reps=5, rng=np.random.default_rng(1), warmup=2, mcl_grid=g)
    (case,) = out["controller"]["cases"]
    assert set(case) == {
        "robots",
        "particles",
        "targets",
        "median_ms",
        "p95_ms",
        "mcl_median_ms",
        "mcl_p95_ms",
    }
    table = format_table(out).splitlines()
    assert (
        table[2].endswith("| MCL median ms | MCL p95 ms |") and table[4].count("|") == 8
    )  # with the targets column
