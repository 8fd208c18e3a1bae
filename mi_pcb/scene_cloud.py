"""The point cloud an integrator renders with: loaded from a file, or baked once per scene."""

from .bake import bake
from .point_cloud import PointCloud


class SceneCloud:
    """Gives a scene its point cloud: `path` loaded once if set, else baked on first use.

    Only the cloud of the most recent scene is kept (Mitsuba scenes take no weak
    references); rendering another scene bakes anew.
    """

    def __init__(self, settings, path=''):
        self.settings = settings
        self.path = path
        self.scene = None
        self.cloud = None

    def get(self, scene):
        if self.cloud is None or (not self.path and scene is not self.scene):
            self.cloud = PointCloud.load(self.path) if self.path else bake(scene, self.settings)
            self.scene = scene
        return self.cloud
