# peekpass: `make run` starts the dashboard on the simulator, `make test` runs every check.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test lint imports typecheck pytest browser-deps bench clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q "torch==2.13.0"
	$(BIN)/python -m pip install -q -e ".[dev,cluster,highway]"
	touch $(STAMP)

# Debian's chromium for the Playwright browser tests (never a downloaded browser).
browser-deps:
	@if [ ! -x /usr/bin/chromium ]; then \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null; \
	  else echo "chromium missing and cannot apt-get it: browser tests will skip"; fi; \
	fi

run: $(STAMP)
	$(BIN)/peekpass serve --backend sim

lint: $(STAMP)
	$(BIN)/ruff check app backend bench drivers experiments planner sim training tests

# The import graph of pyproject.toml's [tool.importlinter] contracts (dependencies point one way).
imports: $(STAMP)
	$(BIN)/lint-imports

typecheck: $(STAMP)
	$(BIN)/mypy

pytest: $(STAMP) browser-deps
	$(BIN)/python -m pytest -q -p no:cacheprovider

test: lint imports typecheck pytest

clean:
	rm -rf $(VENV) .mypy_cache .ruff_cache
