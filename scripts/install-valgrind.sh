#!/bin/sh
# Install valgrind (its callgrind tool counts the instructions that
# `lamina bench --parts instructions` reports; docs/bench.md) on Debian or
# Ubuntu. Runs apt-get through sudo when not root. Does nothing when
# valgrind is already on the PATH.
set -eu

if command -v valgrind >/dev/null 2>&1; then
    echo "valgrind is installed: $(valgrind --version)"
    exit 0
fi
if ! command -v apt-get >/dev/null 2>&1; then
    echo "no apt-get here: install valgrind with your system's package manager" >&2
    exit 1
fi
SUDO=""
if [ "$(id -u)" -ne 0 ]; then
    SUDO="sudo"
fi
$SUDO apt-get update
$SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends valgrind
valgrind --version
