"""What the current Mitsuba variant runs on, in words (for benchmark and reference logs)."""

import os
import platform
import subprocess

import mitsuba as mi


def device_label():
    """The GPU's name under a CUDA variant, else the CPU and its thread count."""
    if mi.variant() and mi.variant().startswith('cuda'):
        try:
            name = subprocess.run(['nvidia-smi', '--query-gpu=name', '--format=csv,noheader'],
                                  capture_output=True, text=True, timeout=10).stdout.strip()
        except (OSError, subprocess.SubprocessError):
            name = ''
        return name.splitlines()[0] if name else 'CUDA device'
    return f'CPU ({platform.machine()}, {os.cpu_count()} threads)'
