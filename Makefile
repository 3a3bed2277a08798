# Each target bootstraps .venv on a fresh machine (python3 with venv is all it needs).
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
HOST ?= 127.0.0.1
PORT ?= 8000
OUT ?= out

.PHONY: run test bench lint gallery clean

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $@

run: $(VENV)/.installed
	$(VENV)/bin/rodpump simulate --well examples/wells/seed_well_01.json --gallery $(OUT)/gallery.png

test: $(VENV)/.installed
	$(PY) -m pytest -q

bench: $(VENV)/.installed
	$(PY) bench/solver.py

lint: $(VENV)/.installed
	$(PY) -m pip install --quiet ruff
	$(VENV)/bin/ruff check rodpump cli tests bench

clean:
	rm -rf $(VENV) $(OUT) .pytest_cache
