"""What a scene's point cloud depends on, as fingerprints that change when a
``mi.traverse(scene)`` edit (followed by ``params.update()``) changes the scene.

The parameters fall into four groups: ``geometry`` (shapes: vertices, transforms),
``material`` (BSDFs and their textures), ``light`` (emitters and their textures) and
``camera`` (sensors: they matter to camera-mode surfels only). An evaluated Dr.Jit array
is known by its variable (an update replaces it, so a new variable means new content;
indices are never shared by two live variables); literals and Python values by their
content. Nothing is copied from the device.
"""

import hashlib

import drjit as dr
import mitsuba as mi

GROUPS = ('geometry', 'material', 'light', 'camera')


def _leaves(value):
    """Depth-1 arrays and plain values making up `value`."""
    if hasattr(type(value), 'DRJIT_STRUCT'):
        for name in type(value).DRJIT_STRUCT:
            yield from _leaves(getattr(value, name))
    elif dr.is_tensor_v(value):
        yield from _leaves(value.array)
    elif dr.is_array_v(value) and dr.depth_v(value) > 1:
        for i in range(len(value)):
            yield from _leaves(value[i])
    else:
        yield value


def _token(value):
    """A short text that changes whenever `value` does (see the module's docstring)."""
    if dr.is_jit_v(value) and value.index != 0 and dr.width(value) > 1:
        return f'v{value.index}:{dr.width(value)}'
    if dr.is_array_v(value):
        return repr(value.numpy().tolist()) if dr.is_jit_v(value) else repr(list(value))
    return repr(value)


def _group(key, node, bsdf_ids, emitter_ids):
    parts = key.split('.')
    if isinstance(node, (mi.Sensor, mi.Film)) or 'film' in parts:
        return 'camera'
    if isinstance(node, mi.Emitter) or 'emitter' in parts or parts[0] in emitter_ids:
        return 'light'
    if isinstance(node, (mi.BSDF, mi.Texture)) or 'bsdf' in parts or parts[0] in bsdf_ids:
        return 'material'
    return 'geometry'


def scene_fingerprint(scene):
    """{group: hex digest} of `scene`'s current parameters, and of which shapes,
    emitters and sensors it holds."""
    params = mi.traverse(scene)
    bsdf_ids = {shape.bsdf().id() for shape in scene.shapes()}
    emitter_ids = {emitter.id() for emitter in scene.emitters()}
    digests = {group: hashlib.blake2b(digest_size=16) for group in GROUPS}
    digests['geometry'].update(repr([s.id() for s in scene.shapes()]).encode())
    digests['light'].update(repr([e.id() for e in scene.emitters()]).encode())
    for key in sorted(params.keys()):
        node = params.properties[key][2]
        digest = digests[_group(key, node, bsdf_ids, emitter_ids)]
        digest.update(key.encode())
        for leaf in _leaves(params[key]):
            digest.update(_token(leaf).encode())
    return {group: digest.hexdigest() for group, digest in digests.items()}


def changed_groups(before, after):
    """The groups whose fingerprints differ (all of them when `before` is None)."""
    if before is None:
        return list(GROUPS)
    return [group for group in GROUPS if before[group] != after[group]]
