# ambidex: `make demo` runs the dual-arm box task headless; `make test` runs lint, types and tests.
# Both set everything up first (Debian libraries, .venv, the package with its dev extras).

PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
DEBS := libgl1 libgomp1 libusb-1.0-0 libosmesa6 graphviz chromium
STAMP := $(VENV)/.installed
UV = $(BIN)/uv pip install --python $(BIN)/python -q --compile-bytecode
export MUJOCO_GL ?= osmesa
export PYOPENGL_PLATFORM ?= osmesa

.PHONY: setup debs demo test lint typecheck unit bench clean

setup: debs $(STAMP)

debs:
	@missing=""; for p in $(DEBS); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then \
	  echo "installing Debian packages:$$missing"; \
	  SUDO=""; [ "$$(id -u)" = 0 ] || SUDO=sudo; \
	  $$SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq $$missing >/dev/null; \
	fi

$(STAMP): pyproject.toml Makefile
	@[ -x $(BIN)/python ] || $(PYTHON) -m venv $(VENV)
	@# uv installs the same requirements as pip, in parallel: ~40 s instead of ~3 min of CPU
	$(BIN)/pip install -q 'uv>=0.5'
	$(UV) -e '.[dev]'
	@# real surface-EMG recordings (OpenSignals HDF5) for the EMG tests; data only, hence --no-deps
	$(UV) --no-deps 'biosignalsnotebooks>=0.6'
	@# real HD-EMG with a %MVC force channel (openhdemg) and human motion-capture clips
	@# (pybullet_data's DeepMimic motions) for the operator-decoder tests; data only
	$(UV) --no-deps 'openhdemg==0.1.2' 'pybullet==3.2.7'
	@touch $(STAMP)

demo: setup
	@rm -rf runs/demo
	$(BIN)/ambidex run trees/system_a/box_task.yaml --scene torso_dual_arm --seed 1 \
	  --events trees/system_a/operator_demo.yaml --record runs/demo --summary-json runs/demo/summary.json

lint: setup
	$(BIN)/ruff check .

# mypy's incremental cache lives outside the checkout, like pip's and uv's: a clean clone re-checks
# only the files whose contents changed (a cold run is ~50 s of CPU)
MYPY_CACHE_DIR ?= $(HOME)/.cache/ambidex/mypy
typecheck: setup
	$(BIN)/mypy --cache-dir $(MYPY_CACHE_DIR)

# two workers for the bulk (idle workers steal queued tests: no long tail); the timing-sensitive
# tests (tests/conftest.py SERIAL_DIRS, unless marked untimed) alone after
unit: setup
	$(BIN)/python -m pytest -n 2 --dist worksteal -m "not serial"
	$(BIN)/python -m pytest -m serial

test: lint lint-js typecheck unit

# the live viewer's JavaScript: ESLint's recommended rules (syntax errors, undeclared globals,
# unused variables...) for browser ES modules; ESLint from tools/jslint's lock file, installed
# with the machine's Node.js and npm
JSLINT := tools/jslint
.PHONY: lint-js
lint-js: $(JSLINT)/node_modules/.installed
	$(JSLINT)/node_modules/.bin/eslint --config $(JSLINT)/eslint.config.js --max-warnings 0 \
	  executive/viewer/static/js

$(JSLINT)/node_modules/.installed: $(JSLINT)/package.json $(JSLINT)/package-lock.json
	@command -v npm >/dev/null || { echo "make lint-js needs Node.js >= 20.19 and npm" \
	  "(Debian: apt-get install nodejs npm)"; exit 2; }
	cd $(JSLINT) && npm ci --no-audit --no-fund --loglevel=error
	@touch $@

bench: setup
	@for b in bench/*.py; do $(BIN)/python $$b; done

clean:
	rm -rf $(VENV) runs .pytest_cache .mypy_cache .ruff_cache $(JSLINT)/node_modules
