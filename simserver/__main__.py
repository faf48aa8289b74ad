"""``python -m simserver ...``: the simulator process (see simserver/node.py)."""

from fleet.proc import run_main
from simserver.node import main

run_main(main)
