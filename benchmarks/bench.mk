# Benchmarks (benchmarks/README.md). Included from the top Makefile: `include benchmarks/bench.mk`.
# Both write reports/bench/latest.json (git-ignored) atomically and print a table; exit 1 when a target fails.
# `.venv/bin/python benchmarks/run.py --quick --publish` also writes the curated, tracked reports/bench/quick.json.
PY ?= .venv/bin/python

.PHONY: bench bench-quick

## bench-quick: headline ratios at 1024^2 and the scale keys (about 2.5 minutes on 2 shared cores)
bench-quick:
	$(PY) benchmarks/run.py --quick

## bench: headline ratios, scaling curves (reports/bench/scaling.png) and `localshade check` wall time
bench:
	$(PY) benchmarks/run.py --full
