# make run   - create .venv, install mlflc, walk configs/varying_speed.yaml
# make test  - install mlflc with its test extras and run the test suite
# make lint  - ruff (lint and format check) and mypy
# make bench - kernel, start-up, memory and sweep throughput
# make reproduce - measure every claim of the paper; writes docs/reproduction.md and docs/reproduction/
# make stability - the gait stability of both paper designs (the README's figures); writes docs/stability.md
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin

.PHONY: run test lint bench reproduce stability install clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(VENV)/.installed: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e .
	touch $@

$(VENV)/.installed-test: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $@ $(VENV)/.installed

$(VENV)/.installed-lint: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[test,lint]'
	touch $@ $(VENV)/.installed $(VENV)/.installed-test

install: $(VENV)/.installed

run: $(VENV)/.installed
	$(BIN)/mlflc run configs/varying_speed.yaml

test: $(VENV)/.installed-test
	$(BIN)/python -m pytest

lint: $(VENV)/.installed-lint
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/ruff format --check src tests benchmarks
	$(BIN)/mypy

bench: $(VENV)/.installed-test
	$(BIN)/python benchmarks/bench.py

reproduce: $(VENV)/.installed
	$(BIN)/mlflc reproduce configs/paper/claims.yaml --out docs/reproduction --markdown docs/reproduction.md --replace

stability: $(VENV)/.installed
	$(BIN)/python -m mlflc.stability.figures docs/stability.md

clean:
	rm -rf $(VENV) build src/*.egg-info src/mlflc/__pycache__/mlflc-*
