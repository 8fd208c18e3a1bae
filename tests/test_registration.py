"""Plugin registration across variants, and the libLLVM choice."""

import mitsuba as mi
import pytest

import mi_pcb
from mi_pcb.llvm import MIN_LLVM_VERSION, llvm_version
from mi_pcb.registry import loaded_libllvm


def test01_plugins_follow_variant_changes(variants_ad_rgb):
    mi.set_variant('scalar_rgb')
    try:
        with pytest.raises(RuntimeError, match="'scalar_rgb' is not supported.*llvm_ad_rgb, "
                                               "cuda_ad_rgb"):
            mi.load_dict({'type': 'pcb_surfels'})
        with pytest.raises(RuntimeError, match='not supported'):
            mi_pcb.bake(None)
    finally:
        mi.set_variant(variants_ad_rgb)
    integrator = mi.load_dict({'type': 'pcb_surfels'})
    assert type(integrator).__name__ == 'PcbSurfelsIntegrator'
    assert isinstance(integrator, mi.SamplingIntegrator)


def test02_libllvm_version_from_file_name():
    assert llvm_version('/usr/lib/x86_64-linux-gnu/libLLVM-19.so') == 19
    assert llvm_version('/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1') == 19
    assert llvm_version('/usr/lib/x86_64-linux-gnu/libLLVM-14.0.6.so.1') == 14
    assert llvm_version('/usr/lib/llvm-17/lib/libLLVM.so') == 17
    assert llvm_version('/usr/lib/libfoo.so') is None


def test03_loaded_libllvm_is_recent_enough(variant_llvm_ad_rgb):
    # About the LLVM backend itself: llvm_ad_rgb only.
    import drjit as dr
    # Running any LLVM kernel loads the library; it must be one Dr.Jit runs correctly.
    assert dr.minimum(mi.Float([1, 5]), 2.0).numpy().tolist() == [1, 2]
    path = loaded_libllvm()
    assert path is not None and llvm_version(path) >= MIN_LLVM_VERSION
