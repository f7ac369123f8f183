# sgpredict: `make demo` and `make test` each set up .venv from nothing, then run.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
PIP    := $(VENV)/bin/pip
STAMP  := $(VENV)/.installed

.PHONY: demo test setup lint format clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PIP) install -q --upgrade pip
	$(PIP) install -q torch==2.13.0
	$(PIP) install -q -e ".[test,hydra]"
	touch $(STAMP)

setup: $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/sgpredict render examples/apartment_full.json -o demo-out/apartment_full.png --style layout
	@echo "wrote demo-out/apartment_full.png"

test: $(STAMP)
	$(VENV)/bin/ruff check sgpredict tests benchmarks
	$(PY) -m pytest

lint: $(STAMP)
	$(VENV)/bin/ruff check sgpredict tests benchmarks
	$(VENV)/bin/ruff format --check sgpredict tests benchmarks

format: $(STAMP)
	$(VENV)/bin/ruff format sgpredict tests benchmarks
	$(VENV)/bin/ruff check --fix sgpredict tests benchmarks

clean:
	rm -rf $(VENV) demo-out .pytest_cache .ruff_cache
