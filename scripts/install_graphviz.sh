#!/usr/bin/env bash
# Install Graphviz (the `dot` program) for `bt-envtool tree --format png|svg` and
# py_trees' `py-trees-render`. Idempotent: does nothing when `dot` is on the PATH.
set -euo pipefail

if command -v dot >/dev/null 2>&1; then
    echo "install_graphviz: Graphviz's dot is present"
    exit 0
fi

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive

echo "install_graphviz: installing graphviz with apt"
$SUDO apt-get update -q
$SUDO apt-get install -y -q graphviz

if ! command -v dot >/dev/null 2>&1; then
    echo "install_graphviz: the graphviz package is installed but \`dot\` is not on the PATH" >&2
    exit 1
fi
echo "install_graphviz: $(dot -V 2>&1)"
