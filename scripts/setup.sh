#!/usr/bin/env bash
# One set-up step for `make run` and `make test` on a fresh Debian 12 or 13 machine.
#
# 1. Python 3 with venv (apt-installed when missing).
# 2. .venv in the repository with the project and its test extras (skipped when
#    pyproject.toml has not changed since the last successful install).
# 3. A software Vulkan driver SAPIEN can use (scripts/install_vulkan.sh).
# 4. Graphviz's `dot` for drawing trees as PNG/SVG (scripts/install_graphviz.sh).
# Idempotent: a second run takes seconds and runs neither pip nor apt.
set -euo pipefail
cd "$(dirname "$0")/.."

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive

PYTHON="${PYTHON:-python3}"
if ! command -v "$PYTHON" >/dev/null 2>&1 || ! "$PYTHON" -c "import venv, ensurepip" >/dev/null 2>&1; then
    echo "setup: installing python3 and python3-venv"
    $SUDO apt-get update -q
    $SUDO apt-get install -y -q python3 python3-venv python3-pip
    PYTHON=python3
fi

stamp=.venv/.bt-envtool-installed
want=$(sha256sum pyproject.toml | cut -d' ' -f1)
if [ ! -x .venv/bin/python ] || [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$want" ]; then
    echo "setup: creating .venv and installing bt-envtool with its test extras"
    [ -x .venv/bin/python ] || "$PYTHON" -m venv .venv
    .venv/bin/python -m pip install -q --upgrade pip
    .venv/bin/python -m pip install -q -e ".[test]"
    echo "$want" > "$stamp"
fi

scripts/install_vulkan.sh .venv/bin/python
scripts/install_graphviz.sh
