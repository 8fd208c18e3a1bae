"""The point cloud an integrator renders with: loaded from a file, or baked once per scene
and baked again when the scene changes."""

import os

import mitsuba as mi

from .bake import bake, relight
from .cloud_cache import CloudCache, scene_key
from .point_cloud import PointCloud
from .scene_fingerprint import changed_groups, scene_fingerprint


def resolve_cloud_file(path):
    """`path` resolved as Mitsuba resolves a scene's files (the scene file's folder first,
    while a scene loads); raises ValueError naming the parameter when no such file exists."""
    resolved = str(mi.file_resolver().resolve(path))
    if not os.path.isfile(resolved):
        raise ValueError(f"mi_pcb: parameter 'point_cloud': no file '{path}' (looked in "
                         f"{', '.join(str(folder) for folder in mi.file_resolver())})")
    return resolved


class SceneCloud:
    """Gives a scene its point cloud: `path` loaded once if set, else baked on first use
    and again whenever the scene's geometry, materials or lights change (a
    ``mi.traverse`` edit; the camera too for camera-mode surfels); an edit of materials
    or lights alone only relights the surfels (:func:`~mi_pcb.bake.relight`: no new
    placement or octree). ``changes`` names what made the last bake (``['scene']`` for a
    new scene). With a `cache` folder, a bake is
    first looked up there by the scene's content (``from_cache`` says whether it was
    found) and stored there after baking.

    Only the cloud of the most recent scene is kept (Mitsuba scenes take no weak
    references); rendering another scene bakes anew.
    """

    def __init__(self, settings, path='', cache='', force=False):
        self.settings = settings
        self.path = resolve_cloud_file(path) if path else ''
        self.force = force
        self.cache = CloudCache(cache)
        self.from_cache = False
        self.scene = None
        self.cloud = None
        self.fingerprint = None
        self.changes = []
        self.pinned = False

    def get(self, scene):
        if self.path:
            if self.cloud is None:
                cloud = PointCloud.load(self.path)
                camera = cloud.settings.get('surfel_mode') == 'camera'
                if cloud.scene_key and cloud.scene_key != scene_key(scene, camera) \
                        and not self.force:
                    raise ValueError(
                        f"mi_pcb: parameter 'point_cloud': '{self.path}' was baked for "
                        "another scene (or this one before an edit); bake it again, or set "
                        "'force_point_cloud' to render with it anyway")
                self.cloud = cloud
            return self.cloud
        fingerprint = scene_fingerprint(scene)
        if scene is not self.scene:
            changes = ['scene']
        else:
            changes = [group for group in changed_groups(self.fingerprint, fingerprint)
                       if group != 'camera' or (self.settings.surfel_mode == 'camera'
                                                and not self.pinned)]
        if self.cloud is None or changes:
            # An edit of materials or lights alone relights the surfels in place: their
            # placement and octree depend on the geometry only.
            relit = self.cloud is not None and self.cloud.placement is not None and \
                set(changes) <= {'material', 'light'}
            make = (lambda: relight(self.cloud, scene, self.settings)) if relit else \
                (lambda: bake(scene, self.settings))
            self.cloud, self.from_cache = self.cache.get(scene, self.settings, make)
            self.scene, self.changes, self.pinned = scene, changes, False
        self.fingerprint = fingerprint
        return self.cloud

    def pin(self, scene, cloud):
        """Renders `scene` with `cloud` from now on, whatever its camera does (frames of a
        camera path share one cloud); an edit of its geometry, materials or lights still
        bakes anew."""
        self.scene, self.cloud, self.fingerprint = scene, cloud, scene_fingerprint(scene)
        self.changes, self.pinned = [], True


def warn_ignored_bake_settings(props, names):
    """With ``point_cloud``, the cloud's own bake settings hold: say so for each one set."""
    given = [name for name in names if name in props]
    if props.get('point_cloud', '') and given:
        mi.Log(mi.LogLevel.Warn, f"mi_pcb: {', '.join(given)} ignored: the point cloud "
               f"'{props['point_cloud']}' keeps the settings it was baked with")



# The public side of a plugin's point cloud (``pcb`` and ``pcb_surfels`` both take these
# methods: a nanobind class takes no mixin), used by the CLI, benchmarks and tests
# instead of the plugin's internals.

def cloud(self):
    """The :class:`~mi_pcb.PointCloud` of the last render, or None (none needed yet)."""
    return self.clouds.cloud


def cloud_for(self, scene):
    """`scene`'s cloud now (baked, loaded from the cache or from ``point_cloud``)."""
    return self.clouds.get(scene)


def pin_cloud(self, scene, cloud):
    """Renders `scene` with `cloud` whatever its camera does (see SceneCloud.pin)."""
    self.clouds.pin(scene, cloud)


def cloud_report(self):
    """Where the last cloud came from ('file', 'cache', 'bake' or None) and which scene
    changes made its bake ('scene' for a new scene; see SceneCloud)."""
    c = self.clouds
    source = None if c.cloud is None else 'file' if c.path else \
        'cache' if c.from_cache else 'bake'
    return {'source': source, 'changes': list(c.changes)}


CLOUD_METHODS = (cloud, cloud_for, pin_cloud, cloud_report)
