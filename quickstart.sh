#!/usr/bin/env bash
# mi_pcb quick start: installs what is missing, then renders the default scene or runs
# the tests.
#
#   ./quickstart.sh render [mi-pcb render options]   -> out/cornell_box.exr (+ .png)
#   ./quickstart.sh test   [pytest options]
#
# Missing pieces it installs: a virtual environment in .venv with this package and its
# test extra, and Debian's libllvm19 when no libLLVM of version 16 or newer exists
# (Dr.Jit's LLVM backend needs one; apt-get as root, or through sudo).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")"
ROOT=$PWD
PY=${PYTHON:-python3}

as_root() {
    if [ "$(id -u)" = 0 ]; then "$@"
    elif command -v sudo >/dev/null; then sudo "$@"
    else echo "quickstart: need root to run: $*" >&2; return 1; fi
}

ensure_libllvm() {
    [ -n "${DRJIT_LIBLLVM_PATH:-}" ] && return 0
    [ -n "$("$PY" mi_pcb/llvm.py)" ] && return 0
    echo "quickstart: no libLLVM >= 16 found; installing Debian's libllvm19" >&2
    if ! command -v apt-get >/dev/null; then
        echo "quickstart: install libLLVM 16 or newer, or set DRJIT_LIBLLVM_PATH" >&2
        exit 1
    fi
    as_root apt-get update -qq
    DEBIAN_FRONTEND=noninteractive as_root apt-get install -y -qq libllvm19 >/dev/null
}

ensure_venv() {
    if [ ! -x .venv/bin/python ]; then
        if ! "$PY" -m venv .venv 2>/dev/null; then
            rm -rf .venv
            echo "quickstart: installing python3-venv" >&2
            as_root apt-get update -qq
            DEBIAN_FRONTEND=noninteractive as_root apt-get install -y -qq python3-venv >/dev/null
            "$PY" -m venv .venv
        fi
    fi
    # (Re)install when the package is missing or pyproject.toml changed since.
    local stamp=.venv/.mi_pcb-installed
    if [ ! -f "$stamp" ] || [ pyproject.toml -nt "$stamp" ] \
        || ! .venv/bin/python -c 'import mi_pcb.llvm' 2>/dev/null; then
        echo "quickstart: installing mi_pcb and its dependencies into .venv" >&2
        .venv/bin/python -m pip install -q --upgrade pip >/dev/null
        .venv/bin/python -m pip install -q -e ".[test]"
        touch "$stamp"
    fi
}

command=${1:-}
shift || true
case "$command" in
    render)
        ensure_libllvm; ensure_venv
        mkdir -p out
        exec .venv/bin/mi-pcb render scenes/cornell_box.xml -o out/cornell_box.exr "$@" ;;
    test)
        ensure_libllvm; ensure_venv
        exec .venv/bin/python -m pytest -q --durations=15 tests "$@" ;;
    *)
        echo "usage: ./quickstart.sh render|test [options]" >&2
        exit 2 ;;
esac
