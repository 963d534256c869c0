# exocal — every set-up step lives here so a fresh machine needs only `make demo` / `make test`.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
export MUJOCO_GL ?= egl
export PYOPENGL_PLATFORM ?= egl

.PHONY: demo test test-fast check bench boards schema sysdeps clean

$(BIN)/.installed: pyproject.toml
	@echo "== setting up $(VENV): exocal and its dependencies (a few minutes the first time)"
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --upgrade pip
	$(BIN)/python -m pip install -e '.[dev]'
	@touch $@
	@echo "== installed: run exocal as $(BIN)/exocal, or 'source $(BIN)/activate' and then exocal"

# Debian packages, installed only when missing: Mesa's EGL for offscreen MuJoCo rendering on the CPU
# (required), poppler's pdftoppm to rasterise the printed boards in a test (optional: skipped without it).
REQUIRED_DEBS := libegl1 libegl-mesa0 libgl1-mesa-dri
OPTIONAL_DEBS := poppler-utils chromium chromium-driver

sysdeps:
	@if command -v dpkg >/dev/null 2>&1; then \
	  SUDO=""; [ "$$(id -u)" = 0 ] || SUDO=sudo; \
	  missing=""; for p in $(REQUIRED_DEBS) $(OPTIONAL_DEBS); do \
	    dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	  if [ -n "$$missing" ]; then \
	    echo "installing$$missing"; \
	    $$SUDO apt-get update -qq || true; \
	    DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq $$missing || \
	      DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq $(REQUIRED_DEBS); \
	  fi; \
	  for p in $(REQUIRED_DEBS); do dpkg -s $$p >/dev/null 2>&1 || { echo "missing Debian package $$p"; exit 1; }; done; \
	fi

demo: sysdeps $(BIN)/.installed
	@echo "== exocal solve --sim: render the simulated Panda, solve, compare with the truth"
	$(BIN)/exocal solve --sim --out runs/demo
	@echo "== next: $(BIN)/exocal --help, docs/workflow.md; export the pose for ROS with"
	@echo "   $(BIN)/exocal export runs/demo/calibration.json --to static-tf --out runs/demo/camera_tf.sh"

# every test (CI runs this), on two pytest-xdist workers, each test file in one worker (its module fixtures
# made once): 137-150 s on an idle 2-core machine vs 224 s serial (docs/benchmarks.md); `make test-fast`
# leaves out the ones marked slow (rendering, end-to-end, real data): under a minute, for the edit-run loop.
TEST_WORKERS ?= 2
test: sysdeps $(BIN)/.installed
	$(BIN)/python -m pytest -q -n $(TEST_WORKERS) --dist loadfile

test-fast: $(BIN)/.installed
	$(BIN)/python -m pytest -q -m "not slow"

check: $(BIN)/.installed
	$(BIN)/ruff check exocal tests bench
	$(BIN)/ruff format --check exocal tests bench
	$(BIN)/mypy exocal
	$(BIN)/lint-imports

bench: sysdeps $(BIN)/.installed
	$(BIN)/python -m bench.run

boards: $(BIN)/.installed
	export SOURCE_DATE_EPOCH=1797033600; for b in large-6x6 coarse-3x3-arm1 coarse-3x3-arm2 even-larger-4x4 hand-4x2 \
	  charuco-a4-6x8-25mm; do $(BIN)/exocal print-board $$b --out boards/$$b.pdf || exit 1; done; \
	$(BIN)/exocal print-board charuco-5x7-36mm --page a3 --out boards/charuco-5x7-36mm.pdf

schema: $(BIN)/.installed
	$(BIN)/exocal schema --out docs/schema

clean:
	rm -rf runs .pytest_cache .mypy_cache .ruff_cache
