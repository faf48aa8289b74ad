"""``python -m controller --robot ID ...``: one searcher process (see controller/node.py)."""

from controller.node import main
from fleet.proc import run_main

run_main(main)
