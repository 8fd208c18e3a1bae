"""Picks a libLLVM that Dr.Jit's LLVM backend can use (version 16 or newer).

Dr.Jit loads libLLVM when it is first imported, and with libLLVM 15 it aborts the
process at the first min/max. This module must therefore run before ``drjit`` is
imported; it never imports it itself.
"""

import glob
import os
import re
import subprocess

#: Oldest libLLVM major version that Dr.Jit 1.5 runs correctly with.
MIN_LLVM_VERSION = 16

#: What to tell a user who has none.
INSTALL_HINT = ("install libLLVM 16 or newer (Debian/Ubuntu: 'apt-get install libllvm19') "
                "or point DRJIT_LIBLLVM_PATH at one")

_SEARCH_GLOBS = [
    '/usr/lib/x86_64-linux-gnu/libLLVM*.so*',
    '/usr/lib/aarch64-linux-gnu/libLLVM*.so*',
    '/usr/lib/llvm-*/lib/libLLVM*.so*',
    '/usr/lib64/libLLVM*.so*',
    '/usr/lib/libLLVM*.so*',
    '/usr/local/lib/libLLVM*.so*',
    '/opt/homebrew/opt/llvm/lib/libLLVM*.dylib',
    '/usr/local/opt/llvm/lib/libLLVM*.dylib',
]


def llvm_version(path):
    """Major version encoded in a libLLVM file name, or None.

    Handles 'libLLVM-19.so', 'libLLVM.so.19.1', 'libLLVM-14.0.6.so.1' and
    '/usr/lib/llvm-17/lib/libLLVM.so'.
    """
    name = os.path.basename(path)
    m = re.match(r'libLLVM-(\d+)', name) or re.match(r'libLLVM\.(?:so|dylib)\.(\d+)', name)
    if m is None:
        m = re.search(r'llvm-(\d+)', path)
    return int(m.group(1)) if m else None


def _ldconfig_paths():
    try:
        out = subprocess.run(['ldconfig', '-p'], capture_output=True, text=True,
                             timeout=5).stdout
    except (OSError, subprocess.SubprocessError):
        return []
    return [line.split('=>')[-1].strip() for line in out.splitlines() if 'libLLVM' in line]


def find_libllvm():
    """Path of the newest libLLVM of version >= MIN_LLVM_VERSION on this system, or None."""
    candidates = set(_ldconfig_paths())
    for pattern in _SEARCH_GLOBS:
        candidates.update(glob.glob(pattern))
    usable = [(llvm_version(p), p) for p in candidates if os.path.isfile(p)]
    usable = [(v, p) for v, p in usable if v is not None and v >= MIN_LLVM_VERSION]
    if not usable:
        return None
    return max(usable)[1]


def configure_libllvm():
    """Sets DRJIT_LIBLLVM_PATH to a usable libLLVM unless the user set it already.

    Returns the path in effect (None when no usable libLLVM exists).
    """
    if os.environ.get('DRJIT_LIBLLVM_PATH'):
        return os.environ['DRJIT_LIBLLVM_PATH']
    path = find_libllvm()
    if path is not None:
        os.environ['DRJIT_LIBLLVM_PATH'] = path
    return path


if __name__ == '__main__':
    # Used by quickstart.sh before any venv exists: prints the usable libLLVM, if any.
    print(find_libllvm() or '')
