# Two commands do all set-up on a fresh machine: `make demo` and `make test`.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
PIP    := $(BIN)/python -m pip --disable-pip-version-check -q

.PHONY: demo test lint bench clean system-deps

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

$(VENV)/.installed-demo: pyproject.toml | $(BIN)/python
	$(PIP) install -e '.[plot]'
	touch $@

$(VENV)/.installed-test: pyproject.toml | $(BIN)/python
	$(PIP) install -e '.[test,plot]'
	touch $@

demo: $(VENV)/.installed-demo
	$(BIN)/drivectl sim config/scenarios/lesson.yaml --out out/lesson

lint: $(VENV)/.installed-test
	$(BIN)/ruff check drivectl tests tools
	$(BIN)/mypy

system-deps:
	@sh tools/install-system-deps.sh

test: lint system-deps
	$(BIN)/pytest

bench: $(VENV)/.installed-test
	$(BIN)/python tools/bench_core.py
	$(BIN)/python tools/bench_loop.py

clean:
	rm -rf $(VENV) out .pytest_cache .mypy_cache .ruff_cache
