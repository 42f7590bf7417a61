# cmech: every target creates .venv and installs what it needs; safe to re-run.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: run solve test lint bench venv sysdeps clean

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[dev,bench,peers,distributed]' || { \
	  echo "optional extra 'peers' (openseespy) did not install: OpenSees benchmarks will be skipped"; \
	  $(PY) -m pip install -q -e '.[dev,bench,distributed]'; }
	touch $(STAMP)

venv: $(STAMP)

# Debian packages: chromium for the browser tests, libblas3 and liblapack3 for openseespy (the OpenSees
# benchmark peer); root, or sudo; skipped tests say so otherwise.
sysdeps:
	@command -v chromium >/dev/null 2>&1 || { \
	  if [ "$$(id -u)" = 0 ]; then apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium; \
	  elif command -v sudo >/dev/null 2>&1; then sudo apt-get update -qq && sudo DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium; \
	  else echo "chromium missing and no root: browser tests will be skipped"; fi; }
	@{ ldconfig -p 2>/dev/null || /sbin/ldconfig -p; } | grep -q 'libblas\.so\.3 ' && \
	  { ldconfig -p 2>/dev/null || /sbin/ldconfig -p; } | grep -q 'liblapack\.so\.3 ' || { \
	  if [ "$$(id -u)" = 0 ]; then apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libblas3 liblapack3; \
	  elif command -v sudo >/dev/null 2>&1; then sudo apt-get update -qq && sudo DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libblas3 liblapack3; \
	  else echo "libblas3/liblapack3 missing and no root: OpenSees peer tests will be skipped"; fi; }

# The main job: the editor with the default example (thesis six-bar) at http://127.0.0.1:8000/
run: $(STAMP)
	$(VENV)/bin/cmech serve

# Headless: solve the default example and print a summary.
solve: $(STAMP)
	$(VENV)/bin/cmech solve examples/ch5_ex2_sixbar.json

lint: $(STAMP)
	$(PY) -m ruff check solver server tests benchmarks
	$(PY) -m mypy

test: lint sysdeps
	$(PY) -m pytest -q

bench: $(STAMP)
	$(VENV)/bin/cmech bench core
	$(VENV)/bin/cmech bench server
	$(VENV)/bin/cmech bench study

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache .mypy_cache
