# The two commands of the README: `make demo` and `make test`. Both set up what they need
# on a fresh machine (idempotently: a second run installs nothing) and then do their job.

PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: demo test test-fast typecheck bench plates setup system clean

setup: system $(STAMP)

# POV-Ray renders; bubblewrap confines it to each render's folder (see docs/security.md).
# Debian's packages, installed when missing: as root directly, otherwise through sudo.
system:
	@missing=""; \
	command -v povray >/dev/null 2>&1 || missing="$$missing povray povray-includes"; \
	command -v bwrap >/dev/null 2>&1 || missing="$$missing bubblewrap"; \
	if [ -n "$$missing" ]; then \
	  if [ "$$(id -u)" = 0 ]; then sudo=""; \
	  elif command -v sudo >/dev/null 2>&1; then sudo="sudo"; \
	  else echo "error: tsvpov needs the Debian packages$$missing; install them as root (apt-get install$$missing) and run make again." >&2; exit 1; fi; \
	  if ! command -v apt-get >/dev/null 2>&1; then \
	    echo "error: no apt-get here; install$$missing with this system's package manager and run make again." >&2; exit 1; fi; \
	  echo "installing$$missing (Debian packages)"; \
	  $$sudo apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$sudo apt-get install -y -qq --no-install-recommends$$missing >/dev/null; \
	fi

# Re-installed only when pyproject.toml changes.
$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV) || { \
	  echo "error: '$(PYTHON) -m venv' failed; install Python 3.11+ with its venv module (Debian: apt-get install python3-venv)." >&2; exit 1; }
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -e '.[all,test]'
	@# one small scene shaded from its lights: Numba compiles the shading's loops into its cache now,
	@# not in the first render
	@rm -rf $(VENV)/warm && $(BIN)/tsvpov scene scenes/long.toml --hairs 60 --width 32 --height 32 -q -o $(VENV)/warm >/dev/null && rm -rf $(VENV)/warm
	@touch $@

demo: setup
	@mkdir -p out
	$(BIN)/tsvpov render scenes/long.toml -o out/long.png
	@echo "open out/long.png"

test: setup typecheck
	$(BIN)/python -m pytest

# The type hints of the package, checked (configured in pyproject.toml).
typecheck: setup
	$(BIN)/python -m mypy

# Everything but the tests that run POV-Ray or take long: for iterating on the model and
# the files.
test-fast: setup
	$(BIN)/python -m pytest -m "not povray and not slow"

plates: setup
	$(BIN)/tsvpov plates -o out/plates --jobs 2

# About 40 minutes on 2 cores, most of it the smooth-strand renders of bench_render.py and the
# 100,000-strand stills of bench_tiles.py.
bench: setup
	$(BIN)/python bench/bench_build.py
	$(BIN)/python bench/bench_render.py
	$(BIN)/python bench/bench_antialias.py
	$(BIN)/python bench/bench_shading.py
	$(BIN)/python bench/bench_scale.py
	$(BIN)/python bench/bench_tiles.py
	$(BIN)/python bench/bench_look.py
	$(BIN)/python bench/bench_animation.py
	$(BIN)/python bench/bench_dynamics.py
	$(BIN)/python bench/bench_fibre_energy.py

clean:
	rm -rf $(VENV) out tests/output .pytest_cache .hypothesis .mypy_cache
