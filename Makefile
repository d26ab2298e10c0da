# Each target installs what it needs into .venv on first use.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: test lint dashboard run bench clean browser doc-check

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --upgrade pip >/dev/null
	$(BIN)/python -m pip install -e ".[test,dev]"
	touch $(STAMP)

# Debian chromium for the browser tests (Playwright drives it; no browser download). Installed
# when missing and apt-get is usable (root); otherwise the browser tests skip outside CI.
browser:
	@command -v chromium >/dev/null 2>&1 || { [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1 \
	  && (apt-get update -qq && apt-get install -y -qq chromium >/dev/null) \
	  || echo "chromium not installed: browser tests will skip (outside CI)"; }

# The layer contracts (pyproject.toml [tool.importlinter]), the contact kernels compiled once,
# then the suite on both cores (pytest-xdist); PYTEST_ARGS adds options, e.g. PYTEST_ARGS="-n 0".
test: $(STAMP) browser
	$(BIN)/python tests/lint_imports.py
	cd tests && ../$(BIN)/python warm_kernels.py
	$(BIN)/python -m pytest -m "not long" -n auto $(PYTEST_ARGS)

# The web dashboard on the default scenario (Scenario 2 with the multi-state filter); prints the
# address to open. HOST/PORT/SCENARIO override the defaults.
HOST ?= 127.0.0.1
PORT ?= 8080
SCENARIO ?=
dashboard: $(STAMP)
	$(BIN)/rollerrig dashboard $(SCENARIO) --host $(HOST) --port $(PORT)

# Scenario 1 (lateral offset with hunting) headless into results/ (a new run replaces the last).
run: $(STAMP)
	$(BIN)/rollerrig run scenario1_hunting --out results/scenario1_hunting --overwrite

# Every command of README.md and docs/ that takes under a minute, run in fresh folders outside
# the checkout (tests/test_doc_commands.py; a few minutes: six full 3D scenarios among them).
doc-check: $(STAMP)
	cd tests && ../$(BIN)/python warm_kernels.py
	$(BIN)/python -m pytest -n 0 -m doc_check tests/test_doc_commands.py $(PYTEST_ARGS)

# Every benchmark script once (prints the performance figures; several minutes). compare_versions.py
# needs a commit to compare with: .venv/bin/python benchmarks/compare_versions.py --against COMMIT.
bench: $(STAMP)
	for b in contact filter_bank filters hil_tick rig engine_floor realtime dashboard_cost install campaign hunting_stability machine_stalls rounding_floor; do \
	  echo "== benchmarks/$$b.py"; $(BIN)/python benchmarks/$$b.py || exit 1; done

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/python tests/lint_imports.py

clean:
	rm -rf $(VENV) .pytest_cache
