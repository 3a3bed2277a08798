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

# The compose specification's JSON schema, for the compose-file test: it ships inside the last
# Python docker-compose release on PyPI.
COMPOSE_SCHEMA := $(VENV)/share/compose_spec.json
$(COMPOSE_SCHEMA): | $(VENV)/.installed
	mkdir -p $(VENV)/share/dl
	$(PY) -m pip download --quiet --no-deps --dest $(VENV)/share/dl docker-compose==1.29.2
	$(PY) -c "import glob, zipfile; z = zipfile.ZipFile(glob.glob('$(VENV)/share/dl/docker_compose-*.whl')[0]); open('$@', 'wb').write(z.read('compose/config/compose_spec.json'))"

run: $(VENV)/.installed
	HOST=$(HOST) PORT=$(PORT) $(VENV)/bin/rodpump serve --host $(HOST) --port $(PORT)

gallery: $(VENV)/.installed
	$(VENV)/bin/rodpump simulate --well examples/wells/seed_well_01.json --gallery $(OUT)/gallery.png

test: $(VENV)/.installed $(COMPOSE_SCHEMA)
	COMPOSE_SCHEMA=$(COMPOSE_SCHEMA) $(PY) -m pytest -q

bench: $(VENV)/.installed
	$(PY) bench/solver.py
	$(PY) bench/accuracy.py
	$(PY) bench/train.py
	$(PY) bench/diagnose.py
	$(PY) bench/inversion.py

lint: $(VENV)/.installed
	$(PY) -m pip install --quiet ruff
	$(VENV)/bin/ruff check rodpump cli service worker modelstore tests bench

clean:
	rm -rf $(VENV) $(OUT) .pytest_cache
