# The two commands of the README. Each sets up what it needs first (scripts/setup.sh is idempotent).
.PHONY: demo test setup bench

setup:
	./scripts/setup.sh

demo: setup
	.venv/bin/alignav demo

test: setup
	.venv/bin/python -m pytest -q

bench: setup
	.venv/bin/alignav bench foundation --out bench/results/foundation.json
