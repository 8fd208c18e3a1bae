"""Shared fixtures, shaped like Mitsuba's own conftest: variant fixtures (every test on
llvm_ad_rgb and, where a CUDA device is usable, on cuda_ad_rgb) and Dr.Jit's caches
freed after each test."""

import os

# Tests bake their clouds: no cache unless a test asks for one (subprocesses inherit it).
os.environ['MI_PCB_CACHE'] = ''

import mi_pcb  # noqa: F401  (before drjit: picks a libLLVM >= 16)
import drjit as dr
import mitsuba as mi
import pytest

AD_RGB_VARIANTS = ('llvm_ad_rgb', 'cuda_ad_rgb')


def cuda_usable():
    """Whether Mitsuba was built with cuda_ad_rgb and Dr.Jit finds a CUDA device."""
    return 'cuda_ad_rgb' in mi.variants() and dr.has_backend(dr.JitBackend.CUDA)


@pytest.fixture(autouse=True)
def clean_up():
    """Frees Dr.Jit's caches after each test, as Mitsuba's own suite does."""
    yield
    dr.sync_thread()
    dr.kernel_history_clear()
    dr.flush_malloc_cache()
    dr.flush_kernel_cache()


@pytest.fixture(params=AD_RGB_VARIANTS)
def variants_ad_rgb(request):
    """Runs a test once per ad_rgb variant; cuda_ad_rgb is skipped without a usable GPU."""
    if request.param == 'cuda_ad_rgb' and not cuda_usable():
        pytest.skip('cuda_ad_rgb: no usable CUDA device')
    mi.set_variant(request.param)
    return request.param


@pytest.fixture
def variant_llvm_ad_rgb():
    """For tests about the LLVM backend itself (the libLLVM it loads)."""
    mi.set_variant('llvm_ad_rgb')
    return 'llvm_ad_rgb'
