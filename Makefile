# exocal — every set-up step lives here so a fresh machine needs only `make demo` / `make test`.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
export MUJOCO_GL ?= egl
export PYOPENGL_PLATFORM ?= egl

.PHONY: demo test check bench boards schema sysdeps clean

$(BIN)/.installed: pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[dev]'
	@touch $@

# Mesa's EGL for offscreen MuJoCo rendering on the CPU (Debian); installed only when missing.
sysdeps:
	@if command -v dpkg >/dev/null 2>&1; then \
	  missing=""; for p in libegl1 libegl-mesa0 libgl1-mesa-dri; do \
	    dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	  if [ -n "$$missing" ]; then \
	    echo "installing$$missing"; \
	    SUDO=""; [ "$$(id -u)" = 0 ] || SUDO=sudo; \
	    $$SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq $$missing; \
	  fi; \
	fi

demo: sysdeps $(BIN)/.installed
	$(BIN)/exocal solve --sim --out runs/demo

test: sysdeps $(BIN)/.installed
	$(BIN)/python -m pytest -q

check: $(BIN)/.installed
	$(BIN)/ruff check exocal tests bench
	$(BIN)/ruff format --check exocal tests bench
	$(BIN)/mypy exocal

bench: sysdeps $(BIN)/.installed
	$(BIN)/python -m bench.run

boards: $(BIN)/.installed
	for b in large-6x6 coarse-3x3-arm1 coarse-3x3-arm2 even-larger-4x4 hand-4x2; do \
	  $(BIN)/exocal print-board $$b --out boards/$$b.pdf || exit 1; done

schema: $(BIN)/.installed
	$(BIN)/exocal schema --out docs/schema

clean:
	rm -rf runs .pytest_cache .mypy_cache .ruff_cache
