# drake_jump: set-up and the two entry points of the README.
#   make run    install into .venv and run the main job
#   make test   install into .venv (with the test extras), Chromium where possible, and run
#               the test suite, one pytest-xdist worker per core (the slowest tests listed)
VENV ?= .venv
PY := $(VENV)/bin/python
OUT ?= results/strengthening

.PHONY: run test venv bench clean

$(VENV)/.installed: pyproject.toml
	@py=$$(bash .ci/find-python) || exit 1; \
	  echo "Using $$py ($$($$py --version))"; \
	  [ -x $(PY) ] || $$py -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip 2>&1 | grep -v '^WARNING: Location' || true
	$(PY) -m pip install --quiet -e ".[test,opensim]" 2>&1 | grep -v '^WARNING: Location' || true
	$(PY) -c "import drake_jump, drake_jump.export, pydrake, numba, cma"
	touch $@

venv: $(VENV)/.installed

run: venv
	$(VENV)/bin/drake-jump study strengthening --out $(OUT)

# The browser test (tests/test_pages.py) needs Chromium: installed here with apt-get when it
# is missing and we are root; quietly, and the tests run (that one skipped) if it cannot be.
test: venv
	@command -v chromium >/dev/null 2>&1 || [ -x /usr/bin/chromium ] || \
	  { [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1 && \
	    echo "Installing chromium (apt-get) for the browser test" && \
	    { apt-get update -qq && DEBIAN_FRONTEND=noninteractive \
	      apt-get install -y -qq --no-install-recommends chromium; } >/dev/null 2>&1; } || true
	$(PY) -m pytest -n auto --durations=15

bench: venv
	$(PY) benchmarks/bench_simulate.py

clean:
	rm -rf $(VENV) results
