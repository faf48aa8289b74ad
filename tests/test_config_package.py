"""fleet/config/ as a package: small modules importing one way, and the names the tree imports from
``fleet.config`` all still there."""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import pytest

import fleet.config

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "fleet" / "config"

#: The package's modules in the order they may import each other: each only those before it.
ORDER = ["errors", "schema", "validate", "yamlio", "overrides", "mapcheck", "load"]


def package_imports(path: Path) -> set[str]:
    """The modules of fleet.config that ``path`` imports (by absolute name, inside functions too)."""
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        names = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            assert node.level == 0, f"{path.name}: relative import (the layer test reads absolute ones)"
            names = [node.module or ""]
        out.update(n.split(".")[2] for n in names if n.startswith("fleet.config."))
    return out


def test_the_modules_are_the_ones_listed():
    assert sorted(p.stem for p in PACKAGE.glob("*.py") if p.stem != "__init__") == sorted(ORDER)


@pytest.mark.parametrize("name", ORDER)
def test_a_module_imports_only_the_modules_before_it(name):
    imported = package_imports(PACKAGE / f"{name}.py")
    assert imported <= set(ORDER[: ORDER.index(name)]), f"{name} imports {sorted(imported)}"


@pytest.mark.parametrize("name", ["__init__", *ORDER])
def test_a_module_is_small_and_says_what_it_is_for(name):
    path = PACKAGE / f"{name}.py"
    assert len(path.read_text().splitlines()) <= 600
    assert ast.get_docstring(ast.parse(path.read_text())), f"{name}.py has no module docstring"


def names_imported_from_fleet_config() -> set[str]:
    out: set[str] = set()
    for folder in ("fleet", "controller", "simserver", "tests", "scripts"):
        for path in (ROOT / folder).rglob("*.py"):
            if PACKAGE in path.parents or "_pb2" in path.name:
                continue
            for node in ast.walk(ast.parse(path.read_text(), str(path))):
                if isinstance(node, ast.ImportFrom) and node.module == "fleet.config":
                    out.update(a.name for a in node.names)
    return out


def test_every_name_the_tree_imports_from_fleet_config_is_there():
    names = names_imported_from_fleet_config()
    assert {"load_config", "ConfigError", "FleetConfig", "ControllerConfig"} <= names
    missing = sorted(n for n in names if not hasattr(fleet.config, n))
    assert not missing, missing
    assert set(fleet.config.__all__) >= {n for n in names if not n.startswith("_")}


def test_the_names_the_package_exports_are_its_modules_own():
    for name in fleet.config.__all__:
        obj = getattr(fleet.config, name)
        home = getattr(obj, "__module__", None)
        if home is not None:
            assert home.startswith("fleet.config."), (name, home)
            assert getattr(importlib.import_module(home), name) is obj
