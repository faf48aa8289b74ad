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
# (the venv starts without pip, which would take 5 CPU-s to set up: this Python's pip puts uv into it,
# or, where this Python has no pip, the venv's own; uv then installs pip with the rest)
$(STAMP): pyproject.toml constraints.txt
	test -x $(BIN)/python || $(PY) -m venv --without-pip $(VENV)
	$(PY) -m pip --python $(BIN)/python install --quiet -c constraints.txt uv 2> /dev/null \
	  || { $(BIN)/python -m ensurepip --default-pip > /dev/null && $(BIN)/python -m pip install --quiet -c constraints.txt uv; }
	$(BIN)/uv pip install --quiet --python $(BIN)/python -c constraints.txt -e '.[dev,ros]'
	touch $(STAMP)

# The project's own bytecode, brought up to date before the fleet's processes start (each of a run's
# processes imports the project's modules; compileall skips what is current). The installed packages'
# bytecode is written by the first process that imports each module, even where PYTHONDONTWRITEBYTECODE
# is set (a process that imports numpy, numba and zenoh from source spends a second more starting): of
# the 7,800 modules installed (mypy's, scipy's, bokeh's...) the whole test suite imports 3,500, and
# compiling them all at install took 25 CPU-s more
BYTECODE := $(BIN)/python -m compileall -q fleet controller simserver > /dev/null
WRITE_BYTECODE := PYTHONDONTWRITEBYTECODE=

run: $(STAMP)
	$(BYTECODE)
	$(WRITE_BYTECODE) $(BIN)/fleet run $(CONFIG)

# The kernels compile once (the demo's simulator and searcher warm-ups fill numba's cache, side by side)
# before the suite's workers start fleets side by side, which would otherwise each compile the same
# kernels on a fresh clone; beside them, one collection of the suite writes the bytecode of what the
# tests import and of pytest's rewritten test modules, which each worker would otherwise write again.
# The suite's files go to the workers longest first, and -n auto is one worker per core plus one for the
# files that mostly wait on the wall clock (tests/conftest.py).
test: $(STAMP)
	$(BYTECODE)
	$(WRITE_BYTECODE) $(BIN)/python -m pytest -q --collect-only > /dev/null & collecting=$$!; \
	  $(WRITE_BYTECODE) $(BIN)/python scripts/warm_kernels.py configs/demo.yaml && wait $$collecting
	$(WRITE_BYTECODE) $(BIN)/python -m pytest -q -n auto --dist loadfile --no-loadscope-reorder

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

# format, lint, types, generated code, tests: the one check command. The tests are make test's, where
# every warning is an error already (pyproject.toml's filterwarnings, which leaves out the deprecation
# warnings of protobuf's, mcap's and rosidl's parser's imports; -W error on the command line would not)
check: lint typecheck
	$(BIN)/python scripts/gen_proto.py --check
	$(MAKE) test

maps: $(STAMP)
	$(BIN)/python scripts/draw_maps.py

proto: $(STAMP)
	$(BIN)/python scripts/gen_proto.py

bench: $(STAMP)
	$(BIN)/fleet bench controller --json
	$(BIN)/fleet bench sim --json

# re-pin constraints.txt to what .venv holds (after installing other versions on purpose), header kept
lock: $(STAMP)
	{ grep '^#' constraints.txt; $(BIN)/python -m pip freeze --all --exclude-editable | grep -iv '^searchfleet'; } > constraints.txt.new
	mv constraints.txt.new constraints.txt

clean:
	rm -rf $(VENV) .pytest_cache .mypy_cache .ruff_cache
