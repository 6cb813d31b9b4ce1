# drake_jump: set-up and the two entry points of the README.
#   make run    install into .venv and run the main job
#   make test   install into .venv (with the test extras), Chromium where possible, and run
#               the test suite, one pytest-xdist worker per core (the slowest tests listed)
#   make test-portable
#               the tests that compare numbers with records, again as on other machines:
#               with other OpenBLAS kernels and with numba compiling for a generic CPU,
#               each with an empty cache (CI runs it after make test)
VENV ?= .venv
PY := $(VENV)/bin/python
OUT ?= results/strengthening

.PHONY: run test test-portable venv bench clean

$(VENV)/.installed: pyproject.toml
	@py=$$(bash .ci/find-python) || exit 1; \
	  echo "Using $$py ($$($$py --version))"; \
	  [ -x $(PY) ] || $$py -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip 2>&1 | grep -v '^WARNING: Location' || true
	$(PY) -m pip install --quiet -e ".[test,opensim]" 2>&1 | grep -v '^WARNING: Location' || true
	$(PY) -c "import drake_jump, drake_jump.export, pydrake, numba, cma"
	touch $@

venv: $(VENV)/.installed

# the study refuses a missing parent folder (as every command does): make it here
run: venv
	mkdir -p $(dir $(OUT))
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

# Another CPU changes the last bits of the static start (SLSQP over BLAS) and of compiled
# code; these variants imitate that here. Each gets an empty cache, so that the start is
# solved and the code compiled under the variant.
PORTABLE_TESTS ?= tests/test_redesign_baseline.py tests/test_regression.py \
	tests/test_simulate_api.py tests/test_countermovement.py
# the end-to-end fast study of test_countermovement (minutes, no recorded numbers) is left out
PORTABLE_SELECT ?= not cli_in_fast_mode
PORTABLE_VARIANTS ?= OPENBLAS_CORETYPE=Prescott OPENBLAS_CORETYPE=Haswell NUMBA_CPU_NAME=generic
test-portable: venv
	@for variant in $(PORTABLE_VARIANTS); do \
	  cache=$$(mktemp -d) || exit 1; \
	  echo "== $$variant, empty cache"; \
	  env $$variant DRAKE_JUMP_CACHE=$$cache $(PY) -m pytest -n auto -q -p no:cacheprovider \
	    -k "$(PORTABLE_SELECT)" $(PORTABLE_TESTS); rc=$$?; rm -rf $$cache; [ $$rc = 0 ] || exit $$rc; \
	done

bench: venv
	$(PY) benchmarks/bench_simulate.py

# the cache of compiled code and solved starts too (drake-jump cache clear): it is keyed
# by content and never stale, so this only frees its space
clean:
	-[ -x $(VENV)/bin/drake-jump ] && $(VENV)/bin/drake-jump cache clear
	rm -rf $(VENV) results
