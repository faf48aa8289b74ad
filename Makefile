# Searchfleet. `make run` and `make test` create .venv and install the project into it when needed.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
CONFIG ?= configs/demo.yaml

.PHONY: run test test-fast check lint format typecheck maps proto bench lock clean

# the versions of constraints.txt (the lock the wire digest is made with), within pyproject.toml's ranges
# (the ros extra too: ROS 2 wheels and rosbags, so the ROS 2 tests run wherever make test does), installed
# by uv (its version pinned there too): the same packages as pip would take, in seconds instead of a minute
$(STAMP): pyproject.toml constraints.txt
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet -c constraints.txt uv
	$(BIN)/uv pip install --quiet --python $(BIN)/python -c constraints.txt -e '.[dev,ros]'
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/fleet run $(CONFIG)

# The kernels compile once (a one-tick demo fleet of one robot fills numba's cache) before the suite's
# workers start fleets side by side, which would otherwise each compile the same kernels on a fresh clone.
# One robot: two controllers would compile the same kernels at once, each on a core; the few that only
# a teammate's footprint calls compile in the suite's first team.
test: $(STAMP)
	$(BIN)/python -m fleet run configs/demo.yaml --no-progress --set sim.duration_s=0.1 \
		--set sim.team_size=1 --set logging.dir=$(VENV)/warm-up > /dev/null
	$(BIN)/python -m pytest -q -n auto --dist loadfile

# unit tests only: no fleet of real processes (about half a minute)
test-fast: $(STAMP)
	$(BIN)/python -m pytest -q -m "not integration"

lint: $(STAMP)
	$(BIN)/ruff format --check .
	$(BIN)/ruff check .

format: $(STAMP)
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

typecheck: $(STAMP)
	$(BIN)/mypy fleet controller simserver tests scripts

# format, lint, types, tests: the one check command
check: lint typecheck
	$(BIN)/python scripts/gen_proto.py --check
	$(BIN)/python -m pytest -q -W error

maps: $(STAMP)
	$(BIN)/python scripts/draw_maps.py

proto: $(STAMP)
	$(BIN)/python scripts/gen_proto.py

bench: $(STAMP)
	$(BIN)/fleet bench controller --json
	$(BIN)/fleet bench sim --json

# re-pin constraints.txt to what .venv holds (after installing other versions on purpose), header kept
lock: $(STAMP)
	{ grep '^#' constraints.txt; $(BIN)/python -m pip freeze --exclude-editable | grep -iv '^searchfleet'; } > constraints.txt.new
	mv constraints.txt.new constraints.txt

clean:
	rm -rf $(VENV) .pytest_cache .mypy_cache .ruff_cache
