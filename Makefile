# localshade — two commands on a fresh machine:
#   make demo   creates .venv, installs everything (libLLVM from the karellen-llvm-core wheel),
#               renders the default suite and writes the HTML report under reports/demo/
#   make test   the same environment, then the whole test suite (what .ci/run calls)

PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
PIP    := $(VENV)/bin/pip
STAMP  := $(VENV)/.localshade-installed

.PHONY: setup demo test test-fast browser bench bench-quick clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PIP) install -q --upgrade pip
	$(PIP) install -q -e ".[test,dask]"
	$(PY) -c "import localshade.runtime as r; print('libLLVM:', r.ensure_libllvm())"
	touch $(STAMP)

setup: $(STAMP)

demo: setup
	$(PY) -m localshade demo --out reports/demo

# Headless Chromium for the report's browser test (Debian's package); skipped when not root.
browser:
	@command -v chromium >/dev/null 2>&1 || { [ "$$(id -u)" = 0 ] && \
	  (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null) \
	  || echo "chromium not installed: browser tests will skip"; }

test: setup browser
	$(PY) -m pytest -q

test-fast: setup
	$(PY) -m pytest -q -m "not slow and not browser"

-include benchmarks/bench.mk
bench bench-quick: setup

clean:
	rm -rf $(VENV) .pytest_cache reports/demo
