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

# One pytest worker per core (pytest-xdist); tests that share an episode (a module-scoped
# fixture) stay on one worker, so it runs once (tests/conftest.py).
test: setup
	.venv/bin/python -m pytest -q -n auto --dist loadgroup tests

lint: setup
	.venv/bin/ruff check .
	.venv/bin/mypy bt_envtool sim_sapien trees
