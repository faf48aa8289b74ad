"""The examples ship inside the package: ``fleet examples DIR``, the links the checkout keeps, the
package data that carries them, ``fleet --version``, and the benchmarks' defaults."""

from __future__ import annotations

import importlib.metadata
import json
import subprocess
import sys
import tomllib
from pathlib import Path

from fleet import examples
from fleet.config import load_config
from fleet.tools.experiments.runner import load_experiment

ROOT = Path(__file__).resolve().parents[1]


def fleet(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "fleet", *args], capture_output=True, text=True, timeout=120, cwd=cwd
    )


def test_the_checkouts_configs_and_experiments_are_the_packages():
    assert (ROOT / "configs").resolve() == examples.CONFIGS
    assert (ROOT / "experiments").resolve() == examples.EXPERIMENTS
    names = {str(p) for p in examples.files()}
    assert {"configs/demo.yaml", "configs/maps/a1_figure8.png", "experiments/b2.yaml"} <= names
    # every map a shipped config names ships too
    for rel in examples.files():
        if rel.parts[0] == "configs" and rel.parent.name == "configs":
            cfg = load_config(examples.ROOT / rel)
            assert cfg.map_path.resolve().is_relative_to(examples.MAPS), rel


def test_the_package_data_globs_are_the_examples_patterns():
    data = tomllib.loads((ROOT / "pyproject.toml").read_text())
    globs = data["tool"]["setuptools"]["package-data"]["fleet"]
    assert sorted(g for g in globs if g.startswith("examples/")) == sorted(
        f"examples/{p}" for p in examples.PATTERNS
    )
    shipped = {p.relative_to(examples.ROOT) for p in examples.ROOT.rglob("*") if p.is_file()}
    shipped = {p for p in shipped if p.suffix not in (".py", ".pyc") and "__pycache__" not in p.parts}
    assert shipped == set(examples.files()), "a file under fleet/examples/ that no pattern ships"


def test_fleet_examples_writes_them_and_refuses_to_overwrite(tmp_path):
    proc = fleet("examples", "ex", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    out = tmp_path / "ex"
    written = sorted(p.relative_to(out) for p in out.rglob("*") if p.is_file())
    assert written == examples.files()
    assert (out / "configs" / "demo.yaml").read_bytes() == (examples.CONFIGS / "demo.yaml").read_bytes()
    cfg = load_config(out / "configs" / "demo.yaml")
    assert cfg.map_path.resolve() == (out / "configs" / "maps" / "a1_figure8.yaml").resolve()
    for exp in sorted((out / "experiments").glob("*.yaml")):
        base = load_experiment(exp).base
        assert base == (out / "configs" / base.name).resolve()

    (out / "configs" / "demo.yaml").write_text("# mine\n")
    again = fleet("examples", "ex", cwd=tmp_path)
    assert again.returncode == 2 and again.stdout == ""
    assert again.stderr.count("\n") == 1 and "exists" in again.stderr and "--force" in again.stderr
    assert (out / "configs" / "demo.yaml").read_text() == "# mine\n"
    forced = fleet("examples", "ex", "--force", cwd=tmp_path)
    assert forced.returncode == 0, forced.stderr
    assert (out / "configs" / "demo.yaml").read_bytes() == (examples.CONFIGS / "demo.yaml").read_bytes()


def test_fleet_version_is_the_distributions(tmp_path):
    proc = fleet("--version", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout == f"searchfleet {importlib.metadata.version('searchfleet')}\n"


def test_the_benchmarks_default_to_the_packages_maps(tmp_path):
    from controller.bench import DEFAULT_MAP
    from fleet.tools.experiments.bench import B2

    assert DEFAULT_MAP.is_relative_to(examples.ROOT) and DEFAULT_MAP.is_file()
    assert B2.is_relative_to(examples.ROOT) and B2.is_file()
    proc = fleet("bench", "sim", "--json", "--seconds", "1", "--robots", "1", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    # beside the shared floorplans (a checkout, as here) Stage's own, for the Stage comparison script;
    # an installed package has none beside it and runs on its b2_tasc (tests/test_installed.py)
    beside = (examples.ROOT.parents[2] / "shared" / "maps" / "hospital_section.yaml").is_file()
    assert json.loads(proc.stdout)["sim"]["map"] == ("hospital_section" if beside else "b2_tasc")
