"""``python -m simserver ...``: the simulator process (see simserver/node.py)."""

from fleet.security import claim_handed

claim_handed()  # before the heavy imports: see fleet.security

from fleet.proc import run_main  # noqa: E402
from simserver.node import main  # noqa: E402

run_main(main)
