# Every target creates or reuses .venv and installs the project into it first.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: venv run test test-all lint bench clean

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet -e ".[dev]"
	touch $(STAMP)

venv: $(STAMP)

## run: the main job, the PAL setup (cooperative swing-up), logged offline
run: $(STAMP)
	$(PY) -m experiments.train +setup=pal

## test: the fast suite (CI runs this); slow learning checks are skipped
test: $(STAMP)
	$(PY) -m pytest -m "not slow" -q

## test-all: everything, including the slow learning checks
test-all: $(STAMP)
	$(PY) -m pytest -q

lint: $(STAMP)
	$(PY) -m ruff check .
	$(PY) -m ruff format --check .

bench: $(STAMP)
	$(PY) -m experiments.bench

clean:
	rm -rf outputs multirun .pytest_cache
