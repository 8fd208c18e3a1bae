"""The octree ray-cast against the brute-force all-surfels ray-cast on the same rays."""

import drjit as dr
import mitsuba as mi
import numpy as np
import pytest

import mi_pcb
from mi_pcb import raycast
from mi_pcb.raycast import NO_HIT, raycast_brute_force, raycast_octree

from mi_pcb.scenes import cornell_box


def random_rays(n, seed):
    """Half from inside the box in all directions, half from outside towards it."""
    rng = np.random.default_rng(seed)
    inside = rng.uniform(-0.9, 0.9, (n // 2, 3))
    outside = rng.normal(0, 1, (n - n // 2, 3))
    outside = 4 * outside / np.linalg.norm(outside, axis=1, keepdims=True)
    o = np.concatenate([inside, outside])
    target = rng.uniform(-1, 1, (n, 3))
    d = np.concatenate([rng.normal(0, 1, (n // 2, 3)), target[n // 2:] - o[n // 2:]])
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return mi.Point3f(o.T.astype(np.float32)), mi.Vector3f(d.T.astype(np.float32))


@pytest.mark.parametrize('radius_scale', [1.0, 1.5])
def test01_octree_matches_brute_force(variants_ad_rgb, radius_scale):
    cloud = mi_pcb.bake(cornell_box(16), surfels=4000, light_samples=1).device()
    o, d = random_rays(2000, seed=1)
    t_tree, i_tree, visits = raycast_octree(cloud, o, d, 0.0, 1e30, radius_scale)
    t_ref, i_ref = raycast_brute_force(cloud, o, d, 0.0, 1e30, radius_scale)
    i_tree, i_ref = i_tree.numpy(), i_ref.numpy()
    assert np.mean(i_ref != NO_HIT) > 0.75   # the box is open at the front
    assert np.array_equal(i_tree, i_ref)
    hit = i_ref != NO_HIT
    assert np.allclose(t_tree.numpy()[hit], t_ref.numpy()[hit], rtol=1e-6)
    # The walk visits far fewer nodes and surfels than there are surfels.
    assert visits.numpy().mean() < 0.25 * len(cloud.radii)


def test02_bounded_rays_and_misses(variants_ad_rgb):
    cloud = mi_pcb.bake(cornell_box(16), surfels=4000, light_samples=1).device()
    o, d = random_rays(500, seed=2)
    # With tmax tiny nothing is hit; pointing away from the box from outside misses.
    _, i_short, _ = raycast_octree(cloud, o, d, 0.0, 1e-6)
    assert np.all(i_short.numpy() == NO_HIT)
    above = dr.zeros(mi.Point3f, 500) + mi.Point3f(0, 0, 5)
    up = dr.zeros(mi.Vector3f, 500) + mi.Vector3f(0, 0, 1)
    _, i_away, _ = raycast_octree(cloud, above, up, 0.0, 1e30)
    assert np.all(i_away.numpy() == NO_HIT)


def test03_opaque_constants_are_kept_for_the_clouds_in_use_only(variants_ad_rgb):
    # One per value, the same array again while in use; a run of re-bakes (one node
    # count each) keeps the last MAX_OPAQUE_CONSTANTS, not all of them.
    first = raycast.opaque_constant(mi.UInt32, 7)
    assert raycast.opaque_constant(mi.UInt32, 7) is first
    for count in range(1000, 1000 + 3 * raycast.MAX_OPAQUE_CONSTANTS):
        value = raycast.opaque_constant(mi.UInt32, count)
        assert value[0] == count
    assert len(raycast._OPAQUE) == raycast.MAX_OPAQUE_CONSTANTS
    assert raycast.opaque_constant(mi.UInt32, 7)[0] == 7


def floor_hits(count, seed):
    """A baked floor (the unit rectangle, z = 0, normal +z) and `count` rays from above
    it down to random points of its middle: (cloud, origins, directions, hit points)."""
    scene = mi.load_dict({'type': 'scene', 'floor': {'type': 'rectangle'},
                          'light': {'type': 'point', 'position': [0, 0, 3]}})
    host = mi_pcb.bake(scene, surfels=3000, light_samples=1)
    rng = np.random.default_rng(seed)
    target = np.concatenate([rng.uniform(-0.8, 0.8, (count, 2)), np.zeros((count, 1))], 1)
    o = target + np.concatenate([rng.uniform(-1, 1, (count, 2)), rng.uniform(0.3, 1, (count, 1))], 1)
    d = (target - o) / np.linalg.norm(target - o, axis=1, keepdims=True)
    return host, mi.Point3f(o.T.astype(np.float32)), mi.Vector3f(d.T.astype(np.float32)), target


def nearest_centres(host, points):
    """Index of the surfel centre nearest each point (brute force)."""
    d = ((points[:, None, :] - host.positions[None]) ** 2).sum(-1)
    return d.argmin(1)


def test04_overlapping_discs_of_a_plane_go_to_the_nearest_centre(variants_ad_rgb):
    # At radius_scale 1.5 the discs of a plane overlap: a ray meets several at one
    # distance. The one whose centre lies nearest the hit point takes it (so each disc
    # stands for about its own cell of the surface), whatever order the walk meets them
    # in (measured: 1997 of 2000 rays). Taking the first one met (CENTRE_BIAS 0) gave 49.9 % of
    # the rays to the nearest centre; a canyon's sunlit strip lost 9-14 % of its light
    # that way.
    host, o, d, target = floor_hits(2000, seed=2)
    cloud = host.device()
    for cast in (raycast_octree, raycast_brute_force):
        hit = np.asarray(cast(cloud, o, d, 0.0, 1e30, 1.5)[1].numpy())
        assert np.all(hit != NO_HIT)
        # float32 distances along the ray separate the keys of centres nearly as near only
        # to about 1e-7 of the distance: all but such near-ties.
        assert np.mean(hit == nearest_centres(host, target)) > 0.99, cast.__name__
