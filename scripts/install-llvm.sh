#!/bin/sh
# Locate, or install, the libLLVM shared library that Mitsuba's LLVM variants
# (llvm_ad_rgb, llvm_ad_spectral) need: Dr.Jit loads it at run time from
# DRJIT_LIBLLVM_PATH. The wheel's code needs LLVM 19 or newer (Debian 12's
# default LLVM 14/15 fails with "Cannot select ... fmaximum"). Prints the
# library's path on the last line of standard output.
#
# Looks at DRJIT_LIBLLVM_PATH, then the system's library folders; when none
# is found, installs Debian's libllvm19 with apt-get (through sudo when not
# root). crates/mitsuba/build.rs runs this once per build of the plugin, so
# `cargo test --release` sets it up on a fresh machine.
set -eu

find_llvm() {
    if [ -n "${DRJIT_LIBLLVM_PATH:-}" ] && [ -f "$DRJIT_LIBLLVM_PATH" ]; then
        echo "$DRJIT_LIBLLVM_PATH"
        return 0
    fi
    for v in 21 20 19; do
        for f in /usr/lib/x86_64-linux-gnu/libLLVM.so.$v.1 /usr/lib/x86_64-linux-gnu/libLLVM-$v.so \
                 /usr/lib/llvm-$v/lib/libLLVM.so.$v.1 /usr/lib/llvm-$v/lib/libLLVM-$v.so \
                 /usr/lib64/libLLVM.so.$v.1 /usr/lib64/libLLVM-$v.so /usr/lib/libLLVM.so.$v.1 /usr/lib/libLLVM-$v.so; do
            if [ -f "$f" ]; then
                echo "$f"
                return 0
            fi
        done
    done
    return 1
}

if path=$(find_llvm); then
    echo "$path"
    exit 0
fi
echo "installing libllvm19 (Mitsuba's LLVM variants need it)" >&2
sh "$(dirname "$0")/apt-install.sh" \
    "no libLLVM 19 or newer found and no apt-get here: install your system's LLVM 19 (or newer) shared library and set DRJIT_LIBLLVM_PATH to it" \
    libllvm19
find_llvm
