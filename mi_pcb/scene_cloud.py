"""The point cloud an integrator renders with: loaded from a file, or baked once per scene."""

import os

import mitsuba as mi

from .bake import bake
from .point_cloud import PointCloud


def resolve_cloud_file(path):
    """`path` resolved as Mitsuba resolves a scene's files (the scene file's folder first,
    while a scene loads); raises ValueError naming the parameter when no such file exists."""
    resolved = str(mi.file_resolver().resolve(path))
    if not os.path.isfile(resolved):
        raise ValueError(f"mi_pcb: parameter 'point_cloud': no file '{path}' (looked in "
                         f"{', '.join(str(folder) for folder in mi.file_resolver())})")
    return resolved


class SceneCloud:
    """Gives a scene its point cloud: `path` loaded once if set, else baked on first use.

    Only the cloud of the most recent scene is kept (Mitsuba scenes take no weak
    references); rendering another scene bakes anew.
    """

    def __init__(self, settings, path=''):
        self.settings = settings
        self.path = resolve_cloud_file(path) if path else ''
        self.scene = None
        self.cloud = None

    def get(self, scene):
        if self.cloud is None or (not self.path and scene is not self.scene):
            self.cloud = PointCloud.load(self.path) if self.path else bake(scene, self.settings)
            self.scene = scene
        return self.cloud
