"""A disk cache of baked point clouds, keyed by everything a cloud depends on.

The key hashes the scene's content as ``mi.traverse`` exposes it (every shape's geometry
and transform, every BSDF, emitter and texture parameter with its plugin class; the
sensors too for camera-mode surfels), the bake settings and this package's version. Any
change to a scene file, a mesh or a texture that reaches the loaded scene changes the
key: a miss, never a stale cloud. Entries are written atomically (a temporary file, then
a rename), so renders sharing the folder never read half a file.

The default folder is ``$MI_PCB_CACHE``, else ``$XDG_CACHE_HOME/mi_pcb`` (or
``~/.cache/mi_pcb``); an empty folder name turns the cache off.
"""

import functools
import hashlib
import os
import re
import time
from importlib import metadata

import drjit as dr
import mitsuba as mi
import numpy as np

from .atomic_write import atomic_path
from .point_cloud import FILE_VERSION, PointCloud
from .scene_fingerprint import _leaves

_OBJECT_ID = re.compile(r'object_\d+')


def default_folder():
    """The cache folder used when the ``cache`` parameter is not given ('' = off)."""
    if 'MI_PCB_CACHE' in os.environ:
        return os.environ['MI_PCB_CACHE']
    base = os.environ.get('XDG_CACHE_HOME') or os.path.join(os.path.expanduser('~'), '.cache')
    return os.path.join(base, 'mi_pcb')


def _package_version():
    try:
        return metadata.version('mi_pcb')
    except metadata.PackageNotFoundError:
        return 'unknown'


@functools.lru_cache(maxsize=None)
def _code_digest():
    """Digest of the package's Python sources (a bake's code: a change to how surfels
    are placed or lit, in a checkout as much as in a release, changes every key)."""
    package = os.path.dirname(os.path.abspath(__file__))
    digest = hashlib.blake2b(digest_size=12)
    for name in sorted(os.listdir(package)):
        if name.endswith('.py'):
            with open(os.path.join(package, name), 'rb') as f:
                digest.update(name.encode() + b'\0' + f.read())
    return digest.hexdigest()


def scene_key(scene, camera=False):
    """Hex key of `scene`'s content as ``mi.traverse`` exposes it (with its sensors when
    `camera`): equal for two loads of the same files, different after any edit."""
    params = mi.traverse(scene)
    entries = []
    for key in params.keys():
        node = params.properties[key][2]
        if isinstance(node, (mi.Sensor, mi.Film)) and not camera:
            continue
        entry = hashlib.blake2b(digest_size=20)
        for leaf in _leaves(params[key]):
            data = np.asarray(leaf.numpy()) if dr.is_array_v(leaf) else np.asarray(leaf)
            entry.update(data.dtype.str.encode() + np.ascontiguousarray(data).tobytes())
        # Unnamed objects are called object_<address>, a name that differs per process,
        # and Mitsuba's loader (merging meshes in parallel) traverses them in no fixed
        # order: the entries are sorted by name and content.
        entries.append(f'{_OBJECT_ID.sub("object", key)} {node.class_name()} '
                       f'{entry.hexdigest()}')
    return hashlib.blake2b('\n'.join(sorted(entries)).encode(), digest_size=20).hexdigest()


def cloud_key(scene, settings, content=None):
    """Hex key of the cloud `settings` (a BakeSettings) bake from `scene` with this
    version of the package and of its cloud files; `content`: the scene's key (scene_key),
    if already known."""
    if content is None:
        content = scene_key(scene, settings.surfel_mode == 'camera')
    text = (f'mi_pcb {_package_version()} {_code_digest()} file {FILE_VERSION} '
            f'{sorted(settings.to_dict().items())} {content}')
    return hashlib.blake2b(text.encode(), digest_size=20).hexdigest()


class CloudCache:
    """``get(scene, settings, bake)``: the cloud from the folder, or `bake()`'s, stored."""

    def __init__(self, folder):
        self.folder = folder

    def path(self, key):
        return os.path.join(self.folder, f'{key}.npz')

    def get(self, scene, settings, bake):
        """(cloud, True when it came from the cache). A baked cloud records the key of
        the scene it was baked from (a file saved from it can then be checked)."""
        # The scene's content is hashed once: the cache's key and the cloud's record.
        content = scene_key(scene, settings.surfel_mode == 'camera')
        path = self.path(cloud_key(scene, settings, content)) if self.folder else None
        if path and os.path.isfile(path):
            start = time.perf_counter()
            cloud = PointCloud.load(path)
            cloud.timings = {'cache load': time.perf_counter() - start}
            return cloud, True
        cloud = bake()
        if cloud is None:   # a scene without area has no cloud to keep
            return None, False
        cloud.scene_key = content
        if path:
            os.makedirs(self.folder, exist_ok=True)
            with atomic_path(path) as tmp:
                cloud.save(tmp)
        return cloud, False
