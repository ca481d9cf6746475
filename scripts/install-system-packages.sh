#!/usr/bin/env bash
# Installs the Debian packages the test suite needs when they are missing: valgrind (memory
# checks), libclang-dev (bindgen in the native master's rust-fmi importer), libtbb12 (the Ecos
# engine's library, tests/test_engines.py), and the Windows cross toolchain with wine
# (binaries/win64, tests/test_win64.py): rustc-web, cargo-web, rust-web-src,
# gcc-mingw-w64-x86-64, wine64.
set -euo pipefail
export DEBIAN_FRONTEND=noninteractive
need=()
command -v valgrind >/dev/null 2>&1 || need+=(valgrind)
ldconfig -p | grep -q "libclang\.so\|libclang-[0-9.]*\.so" || need+=(libclang-dev)
ldconfig -p | grep -q "libtbb\.so\.12" || need+=(libtbb12)
for pkg in rustc-web cargo-web rust-web-src gcc-mingw-w64-x86-64 wine64; do
    dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" || need+=("$pkg")
done
[ ${#need[@]} -eq 0 ] && exit 0
echo "installing Debian packages: ${need[*]} …" >&2
if [ "$(id -u)" -eq 0 ]; then
    apt-get update -qq && apt-get install -y -qq "${need[@]}"
elif command -v sudo >/dev/null 2>&1; then
    sudo apt-get update -qq && sudo apt-get install -y -qq "${need[@]}"
else
    echo "error: install ${need[*]} (apt-get install ${need[*]}) and run again" >&2
    exit 1
fi
