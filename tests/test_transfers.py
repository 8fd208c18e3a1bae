"""The bake's data flow: each array crosses between host and device once, and one
NodeHarmonics serves the bake and the bounces."""

import io

import drjit as dr
import mitsuba as mi
import numpy as np
import pytest

import mi_pcb
from mi_pcb import node_harmonics, transfers
from mi_pcb.bake import relight
from mi_pcb.point_cloud import PointCloud
from mi_pcb.scenes import cornell_box
from mi_pcb.settings import BakeSettings

#: What a bake copies: the surfels' geometry and layers down (the host builds the octree), the
#: octree's order and node arrays up (its surfel ranges once, for the traversals and the
#: node harmonics alike), besides the placement's inputs, made on the host (its lattice
#: and the meshes' buffers and edge tables; the edge clips are computed on the device), and
#: the shapes' one-sidedness and opacity, which the test for surfels inside solids reads.
#: (A node's leaf flag stays on the host: a traversal tells a leaf by its skip.)
DOWN = {'positions', 'normals', 'radii', 'layers'}
UP = {'order', 'bbox_min', 'bbox_max', 'skip', 'start', 'count', 'area', 'radius_max',
      'normal', 'cone_angle'}
PLACEMENT = {'mesh_faces', 'mesh_vertices', 'mesh_texcoords', 'surfel_shape', 'surfel_kind',
             'surfel_sample_0', 'surfel_sample_1', 'surfel_triangle', 'surfel_area',
             'edge_open', 'edge_across', 'one_sided', 'opaque'}


def test01_a_bake_copies_each_array_once(variants_ad_rgb):
    with transfers.counted() as copies:
        cloud = mi_pcb.bake(cornell_box(16), surfels=3000, light_samples=2)
    assert {name for direction, name in copies if direction == 'down'} == DOWN
    placement = {name for name in PLACEMENT if ('up', name) in copies}
    assert {name for direction, name in copies if direction == 'up'} == UP | placement
    assert set(copies.values()) == {1}
    # The light stays on the device until the cloud is saved: then each array comes
    # down once, and a second save copies nothing.
    with transfers.counted() as copies:
        cloud.save(io.BytesIO())
        assert set(copies.values()) == {1}
        assert {name for _, name in copies} == {'albedo', 'emission', 'radiance', 'mirror',
                                                'caustic', 'ior', 'clip0', 'clip1', 'clip2',
                                                'sh_area', 'sh_power'}
        cloud.save(io.BytesIO())
        assert set(copies.values()) == {1}


def test02_host_copies_equal_the_device_arrays(variants_ad_rgb):
    # What the host holds (sorted on the host) is what the device holds (sorted there).
    cloud = mi_pcb.bake(cornell_box(16), surfels=3000, light_samples=2)
    device = cloud.device()
    for name in ('positions', 'normals', 'radii', 'radiance'):
        on_device = np.asarray(getattr(device, name).numpy())
        on_device = on_device.T if on_device.ndim == 2 else on_device
        assert np.array_equal(getattr(cloud, name), on_device), name
    # A saved and loaded cloud renders the same light: its harmonics made the trip.
    buffer = io.BytesIO()
    cloud.save(buffer)
    buffer.seek(0)
    loaded = PointCloud.load(buffer).device()
    assert np.array_equal(loaded.sh_power.numpy(), device.sh_power.numpy())


def test03_relighting_copies_nothing(variants_ad_rgb):
    scene = cornell_box(16)
    settings = BakeSettings(surfels=3000, light_samples=2)
    cloud = mi_pcb.bake(scene, settings)
    with transfers.counted() as copies:
        lit = relight(cloud, scene, settings)
        dr.eval(lit.device().radiance)
    assert not copies
    assert np.array_equal(lit.device().radiance.numpy(), cloud.device().radiance.numpy())


def test04_one_node_harmonics_per_bake(variants_ad_rgb, monkeypatch):
    made = []
    original = node_harmonics.NodeHarmonics.__init__

    def counting_init(self, *args):
        made.append(self)
        original(self, *args)
    monkeypatch.setattr(node_harmonics.NodeHarmonics, '__init__', counting_init)
    # A converged render: the bake sums the harmonics, every bounce re-sums their power.
    pcb = mi.load_dict({'type': 'pcb', 'surfels': 2000, 'light_samples': 2, 'max_depth': -1})
    mi.render(cornell_box(8), integrator=pcb, spp=1)
    assert pcb.bounce_solution().bounces >= 2
    assert len(made) == 1


def test05_surfels_of_degenerate_geometry_are_left_out(variants_ad_rgb):
    # A surfel whose position, normal or area is not finite would spread NaN up the
    # octree to its root (every ray through the cloud would miss): the bake leaves such
    # surfels out with a warning, and the octree build refuses them outright.
    from mi_pcb.bake import _finite
    from mi_pcb.octree import build_octree
    from mi_pcb.surfels import SurfelSamples
    nan = float('nan')
    placement = SurfelSamples(
        p=mi.Point3f([0, nan, 2], [0, 0, 0], [0, 0, 0]), n=mi.Normal3f(0, 0, 1),
        n_geo=mi.Normal3f(0, 0, 1), uv=mi.Point2f(0, 0), area=mi.Float([1, 1, float('inf')]),
        shape=mi.UInt32(0), clip0=mi.Vector3f(0), clip1=mi.Vector3f(0), clip2=mi.Vector3f(0))
    with pytest.warns(UserWarning, match='2 surfels of degenerate geometry'):
        kept = _finite(placement)
    assert len(kept) == 1 and kept.p.numpy().T.tolist() == [[0.0, 0.0, 0.0]]
    with pytest.raises(ValueError, match='1 surfels whose position, normal or radius'):
        build_octree([[0, 0, 0], [nan, 0, 0]], [[0, 0, 1], [0, 0, 1]], [0.1, 0.1])


def test06_records_and_lobes_are_laid_out_in_one_kernel_each(variants_ad_rgb):
    # The device cloud's records (`records`: a node's 16 fields, a disc's 8, a node's 6
    # spread terms) lie element-major, element i's field k at i * K + k; the surfels' harmonic
    # lobes coefficient-major, coefficient k of surfel i at k * N + i. Each is one kernel:
    # a scatter per field ran a kernel each (39 for a bake).
    from mi_pcb.point_cloud import records
    from mi_pcb.sh import clamped_cosine_sh

    def jit_kernels(make):
        with dr.scoped_set_flag(dr.JitFlag.KernelHistory, True):
            dr.kernel_history()
            made = make()
            dr.eval(made)
            history = dr.kernel_history()
        return made, sum(k['type'] == dr.KernelType.JIT for k in history)

    rng = np.random.default_rng(6)
    for k in (16, 8, 6):
        fields = rng.random((k, 1001), np.float32)
        device = [mi.Float(f) for f in fields]
        dr.eval(device)
        out, kernels = jit_kernels(lambda: records(*device))
        assert np.array_equal(out.numpy(), fields.T.ravel()) and kernels == 1
    normals = rng.normal(size=(1001, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    normals = mi.Vector3f(*normals.T.astype(np.float32))
    radii = mi.Float(rng.random(1001, np.float32))
    ranges = (mi.UInt32([0]), mi.UInt32([1001]))
    dr.eval(normals, radii)
    harmonics, kernels = jit_kernels(lambda: node_harmonics.NodeHarmonics(normals, radii,
                                                                           ranges).lobe)
    expected = np.concatenate([(lobe * (dr.pi * radii * radii)).numpy() for lobe in
                               clamped_cosine_sh(normals.x, normals.y, normals.z)])
    # (The same products; on CUDA, ptxas may fuse them into FMAs otherwise in one kernel
    # than in nine: up to an ulp of the terms, each at most about the disc's area.)
    assert kernels == 1
    assert np.allclose(harmonics.numpy(), expected, rtol=0,
                       atol=2.0 ** -21 * float(dr.max(dr.pi * radii * radii)[0]))
