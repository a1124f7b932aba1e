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

# One pytest worker per core (pytest-xdist); a module's tests stay on one worker
# (--dist loadscope), so an episode that several tests share (a module-scoped fixture)
# runs once. (--dist loadgroup with xdist_group marks does not group under pytest 9.2:
# xdist 3.8 renames the node through an attribute pytest no longer reads.)
test: setup
	.venv/bin/python -m pytest -q -n auto --dist loadscope tests

lint: setup
	.venv/bin/ruff check .
	.venv/bin/mypy bt_envtool sim_sapien trees
