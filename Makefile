# rnnctl: `make demo` and `make test` from a fresh clone (Python 3.11, PyPI only).
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: install demo test bench lint clean check-robots

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip

# A non-editable install: tests and demo run the package as users get it.
# Then compile numba's kernels once into the installed package's cache (rnnctl.warmup), so
# that a user's first tick loads them instead of compiling for seconds.
install: $(BIN)/python
	$(BIN)/python -m pip install -q '.[test,extra-solvers,sweep,qpbenchmark,live,peers,planning]'
	$(BIN)/python -m rnnctl.warmup

demo: install
	$(BIN)/python -m rnnctl.demo --out out --no-avoidance-too

test: install
	cd tests && ../$(BIN)/python -m pytest -q -p no:cacheprovider -n 2 --dist loadfile

# The benchmark (about 6 min on 2 cores): benchmarks/results.csv, report.md and the figure
# (what it measures: benchmarks/README.md; the same command without install: benchmarks/run.sh).
bench: install
	$(BIN)/rnnctl bench --duration 3 --window 500 --timeout 120 --out benchmarks

# Every example-robot-data arm's shipped scenario (rnnctl/scenarios/arm-*.toml), 20 s at 1 kHz,
# x {rnn, osqp, proxqp} + rnn without avoidance, graded on issue 9's bars: out/check-robots/summary.md
# (the table in README "The arms"); exit 1 if a bar fails. About 2-3 min on 2 cores (130 s measured).
check-robots: install
	$(BIN)/python tools/check_robots.py --out out/check-robots

lint: $(BIN)/python
	$(BIN)/python -m pip install -q ruff
	$(BIN)/ruff check rnnctl robots tests examples

clean:
	rm -rf out build *.egg-info

# The browser test of replay.html (tests/test_browser.py) in headless Chromium; installs
# Debian's chromium first when it is missing (as root: apt-get).
.PHONY: check-viewer
check-viewer: install
	@command -v chromium >/dev/null || { apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q chromium; }
	cd tests && RNNCTL_REQUIRE_BROWSER=1 ../$(BIN)/python -m pytest -q -p no:cacheprovider -rs test_browser.py
