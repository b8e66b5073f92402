#!/bin/sh
# Install Debian/Ubuntu packages with apt-get, through sudo when not root,
# apt's output on stderr (callers keep stdout for their own result). Used by
# install-llvm.sh and install-valgrind.sh.
#
# Usage: apt-install.sh HINT PACKAGE...   (HINT: printed, exit 1, where there
# is no apt-get)
set -eu
hint=$1
shift
if ! command -v apt-get >/dev/null 2>&1; then
    echo "$hint" >&2
    exit 1
fi
SUDO=""
if [ "$(id -u)" -ne 0 ]; then
    SUDO="sudo"
fi
$SUDO apt-get update >&2
$SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends "$@" >&2
