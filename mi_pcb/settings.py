"""Point-cloud parameters shared by ``mi_pcb.bake`` and every plugin (same names
everywhere); their types, defaults, ranges and docs live in :mod:`mi_pcb.parameters`."""

from dataclasses import dataclass, fields

from .parameters import parameter

_DEFAULTS = {name: parameter('bake', name).default
             for name in ('surfels', 'surfel_mode', 'leaf_size', 'light_samples',
                          'frustum_scale', 'seed')}


@dataclass(frozen=True)
class BakeSettings:
    """How a scene is turned into a surfel point cloud (see the ``bake`` rows of
    :data:`mi_pcb.parameters.PARAMETERS`); each value is checked there on creation."""
    surfels: int = _DEFAULTS['surfels']
    surfel_mode: str = _DEFAULTS['surfel_mode']
    leaf_size: int = _DEFAULTS['leaf_size']
    light_samples: int = _DEFAULTS['light_samples']
    frustum_scale: float = _DEFAULTS['frustum_scale']
    seed: int = _DEFAULTS['seed']

    def __post_init__(self):
        for name in self.names():
            object.__setattr__(self, name, parameter('bake', name).check(getattr(self, name)))

    @classmethod
    def names(cls):
        return [f.name for f in fields(cls)]

    def to_dict(self):
        return {name: getattr(self, name) for name in self.names()}
