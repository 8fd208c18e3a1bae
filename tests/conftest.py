"""Shared fixtures: the llvm_ad_rgb variant, kernel-cache clean-up, small scenes."""

import os

# Tests bake their clouds: no cache unless a test asks for one (subprocesses inherit it).
os.environ['MI_PCB_CACHE'] = ''

import mi_pcb  # noqa: F401  (before drjit: picks a libLLVM >= 16)
import drjit as dr
import mitsuba as mi
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCENES = os.path.join(ROOT, 'scenes')
REFERENCES = os.path.join(ROOT, 'reference_renders')


@pytest.fixture(autouse=True)
def clean_up():
    """Frees Dr.Jit's caches after each test, as Mitsuba's own suite does."""
    yield
    dr.kernel_history_clear()
    dr.flush_malloc_cache()
    dr.flush_kernel_cache()


@pytest.fixture
def variant_llvm_ad_rgb():
    mi.set_variant('llvm_ad_rgb')
    return 'llvm_ad_rgb'
