"""Regenerate fleet/proto/fleet_pb2.py (+ .pyi) from fleet/proto/fleet.proto.

Reproducible: the generator is grpcio-tools' bundled protoc, pinned in pyproject's dev extra, run with
paths relative to the repository so the output does not depend on where the checkout lives.
``python scripts/gen_proto.py --check`` exits 1 if the checked-in module is stale.
"""

from __future__ import annotations

import argparse
import filecmp
import sys
import tempfile
from pathlib import Path

from grpc_tools import protoc

ROOT = Path(__file__).resolve().parents[1]
PROTO_DIR = Path("fleet/proto")
OUTPUTS = ("fleet_pb2.py", "fleet_pb2.pyi")


def generate(out_dir: Path) -> None:
    args = [
        "protoc",
        f"-I{PROTO_DIR}",
        f"--python_out={out_dir}",
        f"--pyi_out={out_dir}",
        str(PROTO_DIR / "fleet.proto"),
    ]
    rc = protoc.main(args)
    if rc != 0:
        raise SystemExit(f"protoc failed with exit code {rc}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--check", action="store_true", help="compare with the checked-in files, write nothing"
    )
    ns = parser.parse_args()
    import os

    os.chdir(ROOT)
    if not ns.check:
        generate(PROTO_DIR)
        print("wrote", ", ".join(str(PROTO_DIR / name) for name in OUTPUTS))
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        generate(Path(tmp))
        stale = [n for n in OUTPUTS if not filecmp.cmp(Path(tmp) / n, PROTO_DIR / n, shallow=False)]
    if stale:
        print(
            "stale generated files:", ", ".join(stale), "- run: python scripts/gen_proto.py", file=sys.stderr
        )
        return 1
    print("generated protobuf modules are up to date")
    return 0


if __name__ == "__main__":
    sys.exit(main())
