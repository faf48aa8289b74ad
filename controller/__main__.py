"""``python -m controller --robot ID ...``: one searcher process (see controller/node.py)."""

from fleet.security import claim_handed

claim_handed()  # before the heavy imports: see fleet.security

from controller.node import main  # noqa: E402
from fleet.proc import run_main  # noqa: E402

run_main(main)
