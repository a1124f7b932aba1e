# The two commands of the README. Both set everything up first (idempotent).
SCENARIO ?= damaged_building
OUT ?= out

.PHONY: setup run scene test lint
setup:
	@scripts/setup.sh

run: setup
	.venv/bin/bt-envtool run $(SCENARIO) --out $(OUT)

scene: setup
	.venv/bin/bt-envtool scene $(SCENARIO) --out $(OUT)

test: setup
	.venv/bin/python -m pytest -q tests

lint: setup
	.venv/bin/ruff check .
	.venv/bin/mypy bt_envtool sim_sapien trees
