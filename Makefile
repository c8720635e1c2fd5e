# peekpass: `make run` starts the dashboard on the simulator, `make test` runs every check.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
UV_VERSION := 0.13.15
# pipefail, so that a filtered install still fails when pip fails
SHELL := bash
.SHELLFLAGS := -o pipefail -c
# pip's notes on this machine's absent local mirrors ("Location ... is ignored"), one per package
PIPQUIET := grep -v "is ignored: it is neither a file nor a directory" || true

.PHONY: lock run test test-slow lint imports typecheck pytest browser-deps bench clean

# Everything installs from requirements.lock (exact versions with hashes, torch's CPU wheel
# included); `make lock` regenerates it from pyproject.toml and tests/test_lock.py fails when the
# two disagree. The project itself goes in editable, without dependencies (they are the lock's).
$(STAMP): pyproject.toml requirements.lock
	@test -x $(BIN)/python || { echo "peekpass: creating $(VENV)"; $(PY) -m venv $(VENV); }
	@echo "peekpass: installing $$(grep -c '^[a-z0-9]' requirements.lock) locked packages into $(VENV) (a few minutes on a fresh machine)"
	@$(BIN)/python -m pip install --require-hashes --no-deps -r requirements.lock 2>&1 | { $(PIPQUIET); } \
	  | awk -v n="$$(grep -c '^[a-z0-9]' requirements.lock)" '/^(Collecting|Processing) / {i++; printf "\r  %d/%d %-40s", i, n, $$2; fflush(); next} /^Requirement already satisfied/ {i++; printf "\r  %d/%d %-40s", i, n, $$4; fflush(); next} /^(ERROR|error)/ {print} END {printf "\r  %d packages from the lock are in place%-40s\n", n, ""}' 
	@echo "peekpass: installing peekpass itself (editable)"
	@$(BIN)/python -m pip install -q --no-deps --no-build-isolation -e . 2>&1 | { $(PIPQUIET); }
	@touch $(STAMP)
	@echo "peekpass: environment ready"

# Regenerate the lock from pyproject.toml (all extras; torch resolves to the CPU wheel on disk).
lock:
	@test -x $(BIN)/python || $(PY) -m venv $(VENV)
	@$(BIN)/python -m pip install -q "uv==$(UV_VERSION)" 2>&1 | { $(PIPQUIET); }
	$(BIN)/uv pip compile pyproject.toml --all-extras --python-version 3.11 --generate-hashes \
	  --find-links /opt/wheels --custom-compile-command "make lock" -o requirements.lock

# Debian's chromium for the Playwright browser tests (never a downloaded browser).
browser-deps:
	@if [ ! -x /usr/bin/chromium ]; then \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null; \
	  else echo "chromium missing and cannot apt-get it: browser tests will skip"; fi; \
	fi

# Ports: `make run PORT=8010 VISER_PORT=8090 ESTOP_PORT=8011` (or PEEKPASS_PORT, ... in the environment).
run: $(STAMP)
	$(BIN)/peekpass serve --backend sim $(if $(PORT),--port $(PORT)) \
	  $(if $(VISER_PORT),--viser-port $(VISER_PORT)) $(if $(ESTOP_PORT),--estop-port $(ESTOP_PORT))

lint: $(STAMP)
	$(BIN)/ruff check app backend bench drivers experiments perception planner recording safety sim training tests tools

# The import graph of pyproject.toml's [tool.importlinter] contracts (dependencies point one way).
imports: $(STAMP)
	$(BIN)/lint-imports

typecheck: $(STAMP)
	$(BIN)/mypy

# Two pytest-xdist workers (the 2-core machine's cores), a test file per worker at a time so
# module-scoped servers and fixtures are built once, every test over 2 s listed at the end (where
# the time goes: issue 34 item 6); then,
# alone, the few tests (marked serial) whose bounds are wall-clock times an issue states.
PYTEST_WORKERS ?= 2
pytest: $(STAMP) browser-deps
	$(BIN)/python -m pytest -q -p no:cacheprovider -m "not slow and not serial" -n $(PYTEST_WORKERS) \
	  --dist loadfile --durations=0 --durations-min=2
	$(BIN)/python -m pytest -q -p no:cacheprovider -m "serial and not slow"

# The long checks (marked slow: the wheel in a fresh virtualenv, every scenario's tuning defaults,
# every figure's quick sweep, the restart and resume paths of tuning jobs and recordings, and every
# seed or variant after the first of a behaviour test: tests/marks.py); .ci/run runs them after
# `make test`, on the same two workers.
test-slow: $(STAMP) browser-deps
	$(BIN)/python -m pytest -q -p no:cacheprovider -m slow -n $(PYTEST_WORKERS) --dist loadfile --durations=10

test: lint imports typecheck pytest

clean:
	rm -rf $(VENV) .mypy_cache .ruff_cache
