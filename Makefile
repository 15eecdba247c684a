# palop: `make run` and `make test` each do all the set-up on a fresh machine.
PY ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test test-slow lint browser bench-quick tables setup clean

$(STAMP): pyproject.toml scripts/setup-system.sh
	bash scripts/setup-system.sh
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[all,test]'
	touch $(STAMP)

setup: $(STAMP)

run: $(STAMP)
	$(BIN)/palop demo

# lint, format check and type check over src/, then the fast tests (exit 5, no test collected, is a pass
# only here: the fast suite may be filtered by the caller)
test: $(STAMP) browser lint
	$(BIN)/python -m pytest -q; rc=$$?; [ $$rc -eq 5 ] && exit 0 || exit $$rc

# headless Chromium for the report and viewer tests (installed when missing and running as root)
browser:
	bash scripts/setup-system.sh --browser

lint: $(STAMP)
	$(BIN)/ruff check src
	$(BIN)/ruff format --check src
	$(BIN)/mypy src

# the long integration tests; selecting none is a failure (exit 5 stays 5)
test-slow: $(STAMP)
	$(BIN)/python -m pytest -q -m slow

# the generated tables of the README and docs/results.md, made anew from the shipped data
tables: $(STAMP)
	$(BIN)/python scripts/tables.py

bench-quick: $(STAMP)
	$(BIN)/python benchmarks/planning.py --quick

clean:
	rm -rf $(VENV) build src/*.egg-info
