# Each target bootstraps .venv on a fresh machine (python3 with venv is all it needs).
# `make run` takes HOST and PORT from make or the environment, else from .env (service/settings.py).
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
OUT ?= out

.PHONY: run test bench lint gallery clean lock

# Installed from the lock file (every dependency pinned); pyproject.toml keeps the ranges. pip's
# output goes to $(VENV)/install.log, shown only when the install fails.
INSTALL_LOG := $(VENV)/install.log
$(VENV)/.installed: pyproject.toml requirements.lock
	$(PYTHON) -m venv $(VENV)
	@echo "installing the locked dependencies into $(VENV) (log: $(INSTALL_LOG))"
	@{ $(PY) -m pip install --quiet --upgrade pip && \
	   $(PY) -m pip install --quiet -c requirements.lock -e '.[test]'; } > $(INSTALL_LOG) 2>&1 \
	  || { cat $(INSTALL_LOG); exit 1; }
	touch $@

# Re-resolve the ranges of pyproject.toml in a fresh venv and pin the result (then review the diff).
LOCK_VENV := $(OUT)/lock-venv
lock:
	rm -rf $(LOCK_VENV)
	$(PYTHON) -m venv $(LOCK_VENV)
	$(LOCK_VENV)/bin/python -m pip install --quiet --upgrade pip
	$(LOCK_VENV)/bin/python -m pip install --quiet -e '.[test]'
	{ echo "# Every dependency of rodpump and its test extra, pinned: what CI (make) and the Dockerfile install."; \
	  echo "# pyproject.toml keeps the ranges. Regenerate with \`make lock\` (a fresh venv's pip freeze; Linux, Python 3.11)."; \
	  $(LOCK_VENV)/bin/python -m pip freeze --exclude-editable --exclude rodpump; } > requirements.lock
	rm -rf $(LOCK_VENV)

# The compose specification's JSON schema, for the compose-file test: it ships inside the last
# Python docker-compose release on PyPI.
COMPOSE_SCHEMA := $(VENV)/share/compose_spec.json
$(COMPOSE_SCHEMA): | $(VENV)/.installed
	mkdir -p $(VENV)/share/dl
	@$(PY) -m pip download --quiet --no-deps --dest $(VENV)/share/dl docker-compose==1.29.2 >> $(INSTALL_LOG) 2>&1 \
	  || { cat $(INSTALL_LOG); exit 1; }
	$(PY) -c "import glob, zipfile; z = zipfile.ZipFile(glob.glob('$(VENV)/share/dl/docker_compose-*.whl')[0]); open('$@', 'wb').write(z.read('compose/config/compose_spec.json'))"

run: $(VENV)/.installed
	$(VENV)/bin/rodpump serve $(if $(HOST),--host $(HOST)) $(if $(PORT),--port $(PORT))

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
	$(PY) bench/field.py
	$(PY) bench/field_draws.py
	$(PY) bench/fleet_loads.py
	$(PY) bench/fleet_scale.py

lint: $(VENV)/.installed
	$(PY) -m pip install --quiet ruff
	$(VENV)/bin/ruff check rodpump cli service worker modelstore tests bench

clean:
	rm -rf $(VENV) $(OUT) .pytest_cache
