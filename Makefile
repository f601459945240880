# acld: `make run` and `make test` do all the set-up on a fresh machine (Python 3.11, gcc).
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: install run test test-slow generate check-generated verify bench clean

install: $(STAMP)

# Reinstall when the packaging or the C sources change: the editable install compiles
# the C kernels once, and a stale library would stay loaded otherwise.
$(STAMP): pyproject.toml setup.py acld/_c_build.py generated/kernels.c generated/kernels.h
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

run: install
	$(BIN)/acld table2
	$(BIN)/acld reproduce --out out

# The default run skips the studies marked slow (large meshes, clusters, signals);
# CI runs them too (`make test-slow`, called by .ci/run).
test: install
	$(BIN)/python -m pytest -q -m "not slow"

test-slow: install
	$(BIN)/python -m pytest -q -m slow

generate: install
	$(BIN)/python -m codegen generate

check-generated: install
	$(BIN)/python -m codegen check

verify: install
	$(BIN)/python -m codegen verify

bench: install
	OPENBLAS_NUM_THREADS=1 $(BIN)/python -m bench --output bench-results.json

clean:
	rm -rf $(VENV) build *.egg-info acld/*.so
