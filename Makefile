# The README's commands. Each sets up what it needs first (scripts/setup.sh is idempotent).
.PHONY: demo test test-fast lint setup bench

setup:
	./scripts/setup.sh

demo: setup
	.venv/bin/alignav demo

test: setup
	.venv/bin/python -m pytest -q

# The edit loop: everything but the tests marked slow (closed loops, real browsers, whole pipelines).
test-fast: setup
	.venv/bin/python -m pytest -q -m "not slow"

lint: setup
	.venv/bin/ruff check .
	.venv/bin/mypy models store

bench: setup
	.venv/bin/alignav bench foundation --out bench/results/foundation.json
