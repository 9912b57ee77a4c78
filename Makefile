PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
TSTAMP := $(VENV)/.installed-test

.PHONY: demo test install bench paper clean fuzz

$(BIN)/python:
	$(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(STAMP): pyproject.toml constraints.txt | $(BIN)/python
	$(BIN)/python -m pip install --quiet -c constraints.txt -e ".[all]"
	touch $@

$(TSTAMP): pyproject.toml constraints.txt | $(BIN)/python
	$(BIN)/python -m pip install --quiet -c constraints.txt -e ".[test]"
	touch $@ $(STAMP)

install: $(STAMP)

## demo: create .venv, install, and run the paper's rectangular 60 N, 0.05 s case
demo: $(STAMP)
	$(BIN)/kneedyn run --preset moeinzadeh1983 --pulse rect --amplitude 60 --duration 0.05 --t-end 0.6 --stop-at-turning --out demo-run.csv
	$(BIN)/kneedyn run --preset moeinzadeh1983 --pulse expsine --amplitude 60 --duration 0.05 --t-end 0.6 --stop-at-turning --out demo-run-expsine.parquet

## test: install with the test extras and run the whole suite, on one worker process per core (at most
## 4: each holds its own compiled kernels, up to 2 GB), which compile the kernels side by side
test: $(TSTAMP)
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/python -m pytest -q -n auto --maxprocesses 4

## fuzz: the fuzz test with a larger profile (300 cases per kind of input, about 10 min)
fuzz: $(TSTAMP)
	KNEEDYN_FUZZ_EXAMPLES=300 $(BIN)/python -m pytest -q -s tests/integration/test_fuzz.py

## bench: this checkout and the baseline commit (BASE, installed in .bench/) side by side in one run
BASE ?= 359700809d8d2266e7a7718eb4d55927da40037b
BASE_PY := .bench/$(BASE)/venv/bin/python

$(BASE_PY):
	rm -rf .bench/$(BASE) && mkdir -p .bench/$(BASE)/src
	git archive $(BASE) | tar -x -C .bench/$(BASE)/src
	$(PY) -m venv .bench/$(BASE)/venv
	$(BASE_PY) -m pip install --quiet --upgrade pip
	$(BASE_PY) -m pip install --quiet -c constraints.txt ".bench/$(BASE)/src[studies]"

bench: $(STAMP) $(BASE_PY)
	$(BIN)/python benchmarks/run.py --baseline $(BASE_PY) --baseline-label base-$(shell echo $(BASE) | cut -c1-7)

paper: $(STAMP)
	$(BIN)/kneedyn paper --out paper-out

clean:
	rm -rf $(VENV) .bench build *.egg-info src/*.egg-info
