"""The canyon's red wall (x = -2, facing the street): the gather of pcb's converged surfel
light, over pi, against what cosine rays from the same points hit (`path` max_depth -1
along each, less the sky seen straight), at the wall's surfel centres and at random
points of the wall, by height band; and the same gathers of the true surfel light (a
path-traced estimate at every surfel's centre: `--truth-rays` cosine rays and the sun's
shadow ray), which leaves the gather's own error alone. Which part of the wall loses the
light: the gather, or the surfels' light?

    python docs/compare_cpu/session19/red_wall_gather.py [--surfels 20000] [--rays 256]
"""
import argparse
import os

import mi_pcb  # noqa: F401
import drjit as dr
import mitsuba as mi
import numpy as np

parser = argparse.ArgumentParser()
parser.add_argument('-m', '--variant', default='llvm_ad_rgb')
parser.add_argument('--surfels', type=int, default=20000)
parser.add_argument('--rays', type=int, default=256)
parser.add_argument('--points', type=int, default=1200)
parser.add_argument('--truth-rays', type=int, default=64)
parser.add_argument('--scene', default=os.path.join(os.path.dirname(os.path.abspath(__file__)),
                                                    '..', 'session17', 'canyon.xml'))
args = parser.parse_args()
mi.set_variant(args.variant)
from mi_pcb.bounces import solve_bounces  # noqa: E402
from mi_pcb.gather import GatherSettings, gather, point_rotation, reference_gather  # noqa: E402

scene = mi.load_file(args.scene, res=16, spp=1)
integrator = mi.load_dict({'type': 'pcb', 'max_depth': -1, 'surfels': args.surfels, 'cache': ''})
cloud = integrator.clouds.get(scene)
settings = integrator.gather_settings
solution = solve_bounces(cloud, settings, -1, integrator.bounce_tolerance, integrator.max_bounces)
device = cloud.device()
P, N = cloud.positions, cloud.normals
rng = np.random.default_rng(0)
wall = np.flatnonzero((np.abs(P[:, 0] + 2) < 1e-3) & (N[:, 0] > 0.9) & (np.abs(P[:, 2]) < 15))
sets = {
    'surfel centres': P[rng.choice(wall, min(args.points, len(wall)), replace=False)],
    'random points': np.stack([np.full(args.points, -2.0), rng.uniform(0, 16, args.points),
                               rng.uniform(-15, 15, args.points)], 1),
}
normal = np.array([1.0, 0.0, 0.0])
path = mi.load_dict({'type': 'path', 'max_depth': -1})
sky_only = mi.load_dict({'type': 'path', 'max_depth': 1})


def surfel_truth(rays):
    """Outgoing radiance of every surfel, path traced at its centre: albedo / pi x (the
    sun's irradiance where its shadow ray is free + pi x the mean radiance of `rays`
    cosine rays)."""
    sun_dir = np.array([0.5, -0.6, -0.3]) / np.linalg.norm([0.5, -0.6, -0.3])
    sun = np.array([6.0, 5.5, 5.0])
    count = len(P)
    origin = P + 1e-3 * N
    p, n = np.repeat(origin, rays, axis=0), np.repeat(N, rays, axis=0)
    frame = mi.Frame3f(mi.Vector3f(n.T.astype(np.float32)))
    u = rng.random((2, len(p))).astype(np.float32)
    ray = mi.Ray3f(mi.Point3f(p.T.astype(np.float32)),
                   frame.to_world(mi.warp.square_to_cosine_hemisphere(mi.Point2f(*u))))
    sampler = mi.load_dict({'type': 'independent'})
    sampler.seed(11, len(p))
    Li = np.asarray(path.sample(scene, sampler, ray)[0].numpy()).T.reshape(count, rays, 3).mean(1)
    shadow = mi.Ray3f(mi.Point3f(origin.T.astype(np.float32)),
                      mi.Vector3f(np.tile(-sun_dir, (count, 1)).T.astype(np.float32)))
    lit = ~np.asarray(scene.ray_test(shadow).numpy())
    cos = np.maximum(N @ -sun_dir, 0.0) * lit
    return cloud.albedo / np.pi * sun * cos[:, None] + cloud.albedo * Li


true_light = surfel_truth(args.truth_rays)
true_radiance = mi.Color3f(true_light.T.astype(np.float32))
true_power = cloud.node_harmonics().power(true_radiance)
pcb_light = np.asarray(solution.radiance.numpy()).T
area = np.pi * cloud.radii ** 2
for label, m in (('red wall', (np.abs(P[:, 0] + 2) < 1e-3) & (N[:, 0] > 0.9)),
                 ('white wall', (np.abs(P[:, 0] - 2) < 1e-3) & (N[:, 0] < -0.9)),
                 ('white wall, y > 11', (np.abs(P[:, 0] - 2) < 1e-3) & (N[:, 0] < -0.9) & (P[:, 1] > 11)),
                 ('street', (np.abs(P[:, 1]) < 1e-3) & (N[:, 1] > 0.9) & (np.abs(P[:, 0]) < 2))):
    w = area[m][:, None]
    ratio = (w * pcb_light[m]).sum(0) / (w * true_light[m]).sum(0) - 1
    print(f'{label} ({m.sum()} surfels): pcb surfel light against the truth, area-weighted, %',
          np.round(100 * ratio, 2), flush=True)
bands = [(0, 4), (4, 8), (8, 12), (12, 16)]
for name, points in sets.items():
    K, count = args.rays, len(points)
    p = np.repeat(points, K, axis=0)
    frame = mi.Frame3f(mi.Vector3f(np.tile(normal, (len(p), 1)).T.astype(np.float32)))
    u = rng.random((2, len(p))).astype(np.float32)
    ray = mi.Ray3f(mi.Point3f((p + 1e-3 * normal).T.astype(np.float32)),
                   frame.to_world(mi.warp.square_to_cosine_hemisphere(mi.Point2f(*u))))
    sampler = mi.load_dict({'type': 'independent'})
    sampler.seed(7, len(p))
    Li = np.asarray(path.sample(scene, sampler, ray)[0].numpy()).T.reshape(count, K, 3)
    sampler.seed(8, len(p))
    Ls = np.asarray(sky_only.sample(scene, sampler, ray)[0].numpy()).T.reshape(count, K, 3)
    hits = (Li - Ls).mean(1)
    gp = mi.Point3f(points.T.astype(np.float32))
    gn = dr.zeros(mi.Vector3f, count) + mi.Vector3f(*normal.tolist())
    rotation = point_rotation(gp)
    octree = np.asarray(gather(device, gp, gn, settings, radiance=solution.radiance,
                               sh_power=solution.sh_power, rotation=rotation)
                        .radiance.numpy()).T / np.pi
    brute = np.asarray(reference_gather(device, gp, gn, settings, radiance=solution.radiance,
                                        rotation=rotation).radiance.numpy()).T / np.pi
    true_gather = np.asarray(gather(device, gp, gn, settings, radiance=true_radiance,
                                    sh_power=true_power, rotation=rotation)
                             .radiance.numpy()).T / np.pi
    true_brute = np.asarray(reference_gather(device, gp, gn, settings, radiance=true_radiance,
                                             rotation=rotation).radiance.numpy()).T / np.pi
    print(f'{name} ({count}, {K} rays each): gather / pi against the rays\' hits, %')
    for lo, hi in bands + [(0, 16)]:
        m = (points[:, 1] >= lo) & (points[:, 1] < hi)
        row = [np.round(100 * (g[m].mean(0) / hits[m].mean(0) - 1), 1)
               for g in (octree, brute, true_gather, true_brute)]
        print(f'  y in [{lo:2d}, {hi:2d}) ({m.sum():4d}): hits {np.round(hits[m].mean(0), 4)}  '
              f'octree {row[0]}  reference {row[1]}  of the true light: octree {row[2]} '
              f'reference {row[3]}',
              flush=True)

# The gather of the true light at the random points under other settings: which one
# closes the loss?
for label, variant in (('no clusters (max_solid_angle 0)', GatherSettings(max_solid_angle=0.0)),
                       ('raster_res 32', GatherSettings(raster_res=32)),
                       ('radius_scale 2.5', GatherSettings(radius_scale=2.5))):
    g = np.asarray(gather(device, gp, gn, variant, radiance=true_radiance, sh_power=true_power,
                          rotation=rotation).radiance.numpy()).T / np.pi
    cells = []
    for lo, hi in bands + [(0, 16)]:
        m = (points[:, 1] >= lo) & (points[:, 1] < hi)
        cells.append(f'[{lo},{hi}) {np.round(100 * (g[m].mean(0) / hits[m].mean(0) - 1), 1)}')
    print(f'  octree of the true light, {label}: ' + '  '.join(cells), flush=True)
