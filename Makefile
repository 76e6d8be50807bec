# gripselect: two commands on a fresh machine with Python >= 3.11 and make.
#   make demo   creates .venv, installs, runs the thesis cube trial, writes out/
#   make test   creates/updates .venv, runs the whole test suite
#   make fuzz   a longer fuzzing run (FUZZ_EXAMPLES=2000 inputs per target), the input gate's targets too
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-stamp

.PHONY: demo test fuzz bench clean core-check

$(STAMP): pyproject.toml
	@$(PY) -c 'import sys; sys.exit(0 if sys.version_info >= (3, 11) else "gripselect needs Python >= 3.11; set PY=python3.11 or newer")'
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q -e '.[all,test]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/gripselect demo --output out

test: $(STAMP) chromium
test: postgresql
	$(BIN)/python -m pytest -q

# a longer fuzzing run: FUZZ_EXAMPLES inputs per target (fewer for the slow CAD targets,
# see tests/fuzzkit.py), random rather than the CI's fixed examples; with the input gate's
# targets (tests/test_fuzz_gate.py: hostile files everywhere, the API with wrong types); inputs that fail
# are also written to build/fuzz-failures/ (minimise them into tests/fuzz_corpus/)
FUZZ_EXAMPLES ?= 2000
fuzz: $(STAMP)
	FUZZ_EXAMPLES=$(FUZZ_EXAMPLES) FUZZ_SAVE_DIR=build/fuzz-failures $(BIN)/python -m pytest -q tests/test_fuzz.py tests/test_fuzz_gate.py -p no:cacheprovider

# headless Chromium for the HTML report's browser tests (they skip, saying so, without it):
# installed with apt-get when it is missing and we are root; never fails the build
.PHONY: chromium
chromium:
	@if command -v chromium >/dev/null 2>&1 || command -v chromium-browser >/dev/null 2>&1; then :; \
	elif command -v apt-get >/dev/null 2>&1 && [ "$$(id -u)" = 0 ]; then \
	  (apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q chromium) \
	    || echo "warning: could not install chromium; the HTML report's browser tests will be skipped"; \
	else echo "note: chromium is not installed (installing it needs apt-get and root); the HTML report's browser tests will be skipped"; fi

# Debian's PostgreSQL server for the service's PostgreSQL tests (they start a throw-away
# cluster as the postgres user, and skip, saying so, without it): installed with apt-get
# when it is missing and we are root; never fails the build
.PHONY: postgresql
postgresql:
	@if ls /usr/lib/postgresql/*/bin/pg_ctl >/dev/null 2>&1; then :; \
	elif command -v apt-get >/dev/null 2>&1 && [ "$$(id -u)" = 0 ]; then \
	  (apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q postgresql) \
	    || echo "warning: could not install postgresql; the service's PostgreSQL tests will be skipped"; \
	else echo "note: postgresql is not installed (installing it needs apt-get and root); the service's PostgreSQL tests will be skipped"; fi

# a fresh install of the core alone (no extras) into build/core-venv plans a STEP part,
# with every optional library unimportable; then the size of that venv (README "Installing")
CORE_VENV := build/core-venv
core-check:
	rm -rf $(CORE_VENV)
	$(PY) -m venv $(CORE_VENV)
	$(CORE_VENV)/bin/python -m pip install -q .
	$(CORE_VENV)/bin/python tests/core_step.py build/core-check
	@du -sh $(CORE_VENV) | sed 's/\t.*/ the core install (build\/core-venv)/'

clean:
	rm -rf $(VENV) out build *.egg-info src/*.egg-info .pytest_cache
