# acld: `make run` and `make test` do all the set-up on a fresh machine (Python 3.11, gcc).
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# The generator's own environment (the venv with SymPy, without building acld), so that
# `check-generated` reads generated/ before anything is compiled from it.
CODEGEN_STAMP := $(VENV)/.codegen

DOCS_STAMP := $(VENV)/.docs

.PHONY: install run test test-slow generate check-generated verify bench docs clean

# The `acld` command: pip's console script replaced by a small C launcher that starts
# Python with SIGINT/SIGTERM blocked until acld's handlers are in place, so that a signal
# during the interpreter's own start-up gets one line and 130/143 (acld/_launcher.c). It
# runs every time (a check, or a compile of well under a second): a `pip install` since
# the last `make install` wrote pip's script again.
install: $(STAMP)
	@$(BIN)/python -m acld._launcher $(BIN)/acld

# Reinstall when the packaging or the C sources change: the editable install compiles
# the C kernels once, and a stale library would stay loaded otherwise.
# Each step says what it does: the quiet pip installs take a minute or two on a fresh machine.
$(STAMP): pyproject.toml setup.py acld/_c_build.py generated/kernels.c generated/kernels.h
	@test -x $(BIN)/python || { echo "make: creating the virtual environment $(VENV) ($(PYTHON))"; \
	  $(PYTHON) -m venv $(VENV); }
	@echo "make: upgrading pip in $(VENV)"
	@$(BIN)/python -m pip install --quiet --upgrade pip
	@echo "make: installing acld with its test extras and compiling the C kernels (about 1-2 min the first time)"
	@$(BIN)/python -m pip install --quiet -e '.[test]'
	@touch $(STAMP)
	@echo "make: acld installed in $(VENV)"

# Sphinx, numpydoc and the Markdown parser, on top of the test install.
$(DOCS_STAMP): $(STAMP)
	@echo "make: installing the documentation tools (Sphinx, numpydoc, myst-parser)"
	@$(BIN)/python -m pip install --quiet -e '.[test,docs]'
	@touch $(DOCS_STAMP)

# The SymPy pin is read from pyproject.toml's `codegen` extra (its one definition).
$(CODEGEN_STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet $$($(BIN)/python -c 'import tomllib; \
	  print(*tomllib.load(open("pyproject.toml", "rb"))["project"]["optional-dependencies"]["codegen"])')
	touch $(CODEGEN_STAMP)

run: install
	$(BIN)/acld table2
	$(BIN)/acld reproduce --out out

# The default run skips the studies marked slow (large meshes, clusters, signals);
# CI runs them too (`make test-slow`, called by .ci/run).
# (ACLD_TEST_INSTALLED_LAUNCHER: the tests check the `acld` that `make install` put in place.)
test: install
	ACLD_TEST_INSTALLED_LAUNCHER=1 $(BIN)/python -m pytest -q -m "not slow"

test-slow: install
	ACLD_TEST_INSTALLED_LAUNCHER=1 $(BIN)/python -m pytest -q -m slow

generate: $(CODEGEN_STAMP)
	$(BIN)/python -m codegen generate

# Checks before it builds: a tampered generated/ must fail here, not be compiled first.
check-generated: $(CODEGEN_STAMP)
	$(BIN)/python -m codegen check

verify: install
	$(BIN)/python -m codegen verify

bench: install
	OPENBLAS_NUM_THREADS=1 $(BIN)/python -m bench --output bench-results.json

# The documentation, warnings as errors; the configuration, command-line, examples and
# API pages are generated from the code at each build (docs/generate.py).
docs: $(DOCS_STAMP)
	@echo "make: building the documentation in docs/_build/html"
	$(BIN)/python -m sphinx -W --keep-going -E -q -b html docs docs/_build/html

clean:
	rm -rf $(VENV) build *.egg-info acld/*.so acld/*/*.so docs/_build docs/_generated
