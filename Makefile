PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
TSTAMP := $(VENV)/.installed-test

.PHONY: demo test install bench paper clean

$(BIN)/python:
	$(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e .
	touch $@

$(TSTAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e ".[test]"
	touch $@ $(STAMP)

install: $(STAMP)

## demo: create .venv, install, and run the paper's rectangular 60 N, 0.05 s case
demo: $(STAMP)
	$(BIN)/kneedyn run --preset moeinzadeh1983 --pulse rect --amplitude 60 --duration 0.05 --t-end 0.6 --stop-at-turning --out demo-run.csv
	$(BIN)/kneedyn run --preset moeinzadeh1983 --pulse expsine --amplitude 60 --duration 0.05 --t-end 0.6 --stop-at-turning --out demo-run-expsine.parquet

## test: install with the test extras and run the whole suite
test: $(TSTAMP)
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/python -m pytest -q

bench: $(STAMP)
	$(BIN)/python benchmarks/run.py

paper: $(STAMP)
	$(BIN)/kneedyn paper --out paper-out

clean:
	rm -rf $(VENV) build *.egg-info src/*.egg-info
