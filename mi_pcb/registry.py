"""Registers the mi_pcb plugins with Mitsuba for the current variant.

Integrator classes derive from per-variant Mitsuba classes, so each plugin module is
(re)imported after every variant change, as Mitsuba does with its own Python
integrators. Unsupported variants get factories that fail with a clear message.
"""

import importlib
import sys

import mitsuba as mi

from .llvm import INSTALL_HINT, MIN_LLVM_VERSION, llvm_version

#: Variants whose kernels mi_pcb implements.
SUPPORTED_VARIANTS = ('llvm_ad_rgb', 'cuda_ad_rgb')

#: Plugin modules under mi_pcb.plugins, each registering one Mitsuba plugin.
PLUGINS = {'pcb_surfels': 'mi_pcb.plugins.pcb_surfels', 'pcb': 'mi_pcb.plugins.pcb'}


def loaded_libllvm():
    """Path of the libLLVM this process has mapped (Linux), or None."""
    try:
        with open('/proc/self/maps') as f:
            for line in f:
                if 'libLLVM' in line:
                    return line.split()[-1]
    except OSError:
        pass
    return None


def variant_problem(variant):
    """Why mi_pcb cannot run under `variant`, or None when it can."""
    if variant is None:
        return "no Mitsuba variant is set; call mi.set_variant('llvm_ad_rgb') or 'cuda_ad_rgb'"
    if variant not in SUPPORTED_VARIANTS:
        return (f"Mitsuba variant '{variant}' is not supported by mi_pcb; "
                f"use one of: {', '.join(SUPPORTED_VARIANTS)}")
    if variant.startswith('llvm'):
        import drjit as dr
        path = loaded_libllvm()
        version = llvm_version(path) if path else None
        if not dr.has_backend(dr.JitBackend.LLVM) or (version is not None
                                                      and version < MIN_LLVM_VERSION):
            found = f" (found {path})" if path else ""
            return (f"the LLVM backend needs libLLVM {MIN_LLVM_VERSION} or newer{found}: "
                    f"{INSTALL_HINT}; import mi_pcb before drjit so that it can pick one")
    return None


def check_variant():
    """Raises RuntimeError unless the current variant can run mi_pcb."""
    problem = variant_problem(mi.variant())
    if problem is not None:
        raise RuntimeError('mi_pcb: ' + problem)


def _failing_factory(message):
    def factory(props):
        raise RuntimeError('mi_pcb: ' + message)
    return factory


def register(variant):
    """Registers every plugin for `variant` (called on each variant change)."""
    if variant is None:
        return
    problem = variant_problem(variant)
    for name, module_name in PLUGINS.items():
        if problem is not None:
            mi.register_integrator(name, _failing_factory(problem))
        elif module_name in sys.modules:
            importlib.reload(sys.modules[module_name])
        else:
            importlib.import_module(module_name)


def install():
    """Registers now and after each later mi.set_variant."""
    mi.detail.add_variant_callback(lambda old, new: register(new))
    register(mi.variant())
