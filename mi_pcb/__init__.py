"""mi_pcb: point-based color bleeding for Mitsuba 3.

``import mi_pcb`` registers the plugins (``pcb_surfels``, ...) for the current
Mitsuba variant and again whenever ``mi.set_variant`` changes it. It must come
before the first ``import drjit`` / ``import mitsuba`` of the process when the
LLVM backend is to be used, so that a libLLVM >= 16 is picked.
"""

from .llvm import configure_libllvm

LIBLLVM_PATH = configure_libllvm()

from .registry import SUPPORTED_VARIANTS, check_variant  # noqa: E402
from .settings import BakeSettings  # noqa: E402
from .point_cloud import PointCloud  # noqa: E402
from .bake import bake  # noqa: E402
from . import registry as _registry  # noqa: E402

_registry.install()

__all__ = ['bake', 'BakeSettings', 'PointCloud', 'SUPPORTED_VARIANTS', 'check_variant',
           'LIBLLVM_PATH']
