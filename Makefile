# drake_jump: set-up and the two entry points of the README.
#   make run    install into .venv and run the main job
#   make test   install into .venv (with the test extras) and run the test suite
VENV ?= .venv
PY := $(VENV)/bin/python
OUT ?= results/strengthening

.PHONY: run test venv bench clean

$(VENV)/.installed: pyproject.toml
	@py=$$(bash .ci/find-python) || exit 1; \
	  echo "Using $$py ($$($$py --version))"; \
	  [ -x $(PY) ] || $$py -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip 2>&1 | grep -v '^WARNING: Location' || true
	$(PY) -m pip install --quiet -e ".[test]" 2>&1 | grep -v '^WARNING: Location' || true
	$(PY) -c "import drake_jump, pydrake, numba, cma" 
	touch $@

venv: $(VENV)/.installed

run: venv
	$(VENV)/bin/drake-jump study strengthening --out $(OUT)

test: venv
	$(PY) -m pytest

bench: venv
	$(PY) benchmarks/bench_simulate.py

clean:
	rm -rf $(VENV) results
