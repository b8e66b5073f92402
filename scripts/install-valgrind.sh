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
sh "$(dirname "$0")/apt-install.sh" "no apt-get here: install valgrind with your system's package manager" valgrind
valgrind --version
