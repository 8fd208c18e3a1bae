"""Point-cloud parameters shared by ``mi_pcb.bake`` and every plugin (same names everywhere)."""

import os
from dataclasses import dataclass, fields

SURFEL_MODES = ('area', 'camera')

#: Peak host memory of a bake per requested surfel: 600-640 bytes per placed surfel
#: measured (llvm_ad_rgb, 2e5 and 1e6 surfels, peak RSS), twice as many surfels placed
#: where every surface is two-sided (back twins).
BAKE_BYTES_PER_SURFEL = 1300


def host_memory_bytes():
    """Physical memory of this host."""
    return os.sysconf('SC_PAGE_SIZE') * os.sysconf('SC_PHYS_PAGES')


def max_surfels():
    """The most surfels whose bake fits this host's memory."""
    return host_memory_bytes() // BAKE_BYTES_PER_SURFEL


@dataclass(frozen=True)
class BakeSettings:
    r"""How a scene is turned into a surfel point cloud.

    .. list-table::
       :header-rows: 1

       * - Parameter
         - Type
         - Description
         - Default
       * - surfels
         - int
         - Target number of surfels. ``area`` mode places exactly this many (plus a
           back-facing twin on two-sided materials); ``camera`` mode aims at it by a
           pilot pass that measures the surfaces crossed per ray.
         - 200000
       * - surfel_mode
         - string
         - ``area``: stratified, area-proportional placement over every shape.
           ``camera``: rays from the sensor through a frustum enlarged by
           ``frustum_scale``, a surfel at every surface each ray crosses.
         - ``area``
       * - leaf_size
         - int
         - Most surfels in one octree leaf.
         - 8
       * - light_samples
         - int
         - Emitter samples per surfel for its direct light (with visibility).
         - 16
       * - frustum_scale
         - float
         - ``camera`` mode: enlargement of the sensor's frustum, per image axis (>= 1).
         - 1.5
       * - seed
         - int
         - Seed of the surfels' light samples.
         - 0
    """
    surfels: int = 200_000
    surfel_mode: str = 'area'
    leaf_size: int = 8
    light_samples: int = 16
    frustum_scale: float = 1.5
    seed: int = 0

    def __post_init__(self):
        def fail(name, what):
            raise ValueError(f"mi_pcb: parameter '{name}' {what} "
                             f"(got {getattr(self, name)!r})")
        for name in ('surfels', 'leaf_size', 'light_samples', 'seed'):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int):
                fail(name, 'must be an integer')
        if self.surfels < 1:
            fail('surfels', 'must be at least 1')
        # Refused before any array is allocated (numpy would ask for terabytes).
        if self.surfels > max_surfels():
            fail('surfels', f'must be at most {max_surfels()}: a bake takes '
                 f'{BAKE_BYTES_PER_SURFEL} bytes per surfel and this host has '
                 f'{host_memory_bytes() / 2**30:.1f} GiB of memory')
        if self.surfel_mode not in SURFEL_MODES:
            fail('surfel_mode', f"must be one of {', '.join(SURFEL_MODES)}")
        if not 1 <= self.leaf_size <= 1024:
            fail('leaf_size', 'must lie in [1, 1024]')
        if self.light_samples < 1:
            fail('light_samples', 'must be at least 1')
        if not isinstance(self.frustum_scale, (int, float)) or not self.frustum_scale >= 1.0:
            fail('frustum_scale', 'must be a number >= 1')
        if self.seed < 0:
            fail('seed', 'must be >= 0')

    @classmethod
    def names(cls):
        return [f.name for f in fields(cls)]

    @classmethod
    def from_properties(cls, props):
        """Reads the settings from a Mitsuba ``Properties`` object, defaults for the rest."""
        defaults = cls()
        values = {}
        for name in cls.names():
            default = getattr(defaults, name)
            if name in props:
                value = props[name]
                values[name] = float(value) if isinstance(default, float) else value
            else:
                values[name] = default
        return cls(**values)

    def to_dict(self):
        return {name: getattr(self, name) for name in self.names()}
