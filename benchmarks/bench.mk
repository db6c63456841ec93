# Benchmarks (benchmarks/README.md). Included from the top Makefile: `include benchmarks/bench.mk`.
# Both write reports/bench/latest.json atomically and print a table; exit 1 when a target fails.
PY ?= .venv/bin/python

.PHONY: bench bench-quick

## bench-quick: headline ratios at 1024^2 (under 3 minutes on 2 cores)
bench-quick:
	$(PY) benchmarks/run.py --quick

## bench: headline ratios, scaling curves (reports/bench/scaling.png) and `localshade check` wall time
bench:
	$(PY) benchmarks/run.py --full
