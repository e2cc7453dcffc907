# The two commands of the README: `make demo` and `make test`. Both set up what they need
# on a fresh machine (idempotently: a second run installs nothing) and then do their job.

PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: demo test bench setup clean

setup: $(STAMP)

# Re-installed only when pyproject.toml changes.
$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV) || { \
	  echo "error: '$(PYTHON) -m venv' failed; install Python 3.11+ with its venv module (Debian: apt-get install python3-venv)." >&2; exit 1; }
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -e '.[test]'
	@touch $@

demo: setup
	@mkdir -p out
	$(BIN)/tsvpov build scenes/plate2.toml -o out/plate2.npz

test: setup
	$(BIN)/python -m pytest

bench: setup
	$(BIN)/python bench/bench_build.py

clean:
	rm -rf $(VENV) out tests/output .pytest_cache .hypothesis
