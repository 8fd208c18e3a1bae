"""The canyon's surfel light against the truth at the surfels: where does converged pcb
lose its red (last session: -4.4 % in the image, 0.2 % at max_depth 3)?

For surfels of the street's three faces (the red house's wall, the white house's wall,
the street between them), the outgoing radiance that pcb's bounces converge to against a
path-traced estimate at the same points: albedo / pi x (the sun's irradiance, by its
shadow ray, + pi x the mean radiance of cosine-distributed rays, `path` max_depth -1 along
each), split into direct (the sun, and the sky seen straight) and indirect.

    python docs/compare_cpu/session19/surfel_truth.py [--surfels 20000] [--rays 1024]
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
parser.add_argument('--rays', type=int, default=1024)
parser.add_argument('--per-face', type=int, default=200)
args = parser.parse_args()
mi.set_variant(args.variant)
from mi_pcb.bounces import solve_bounces  # noqa: E402
from mi_pcb.gather import gather, index_rotation, reference_gather  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
scene = mi.load_file(os.path.join(HERE, '..', 'session17', 'canyon.xml'), res=16, spp=1)
integrator = mi.load_dict({'type': 'pcb', 'max_depth': -1, 'surfels': args.surfels,
                           'cache': ''})
cloud = integrator.clouds.get(scene)
solution = solve_bounces(cloud, integrator.gather_settings, -1, integrator.bounce_tolerance,
                         integrator.max_bounces)
total = np.asarray(solution.radiance.numpy()).T
direct = np.asarray(cloud.device().radiance.numpy()).T
P, N, albedo = cloud.positions, cloud.normals, cloud.albedo
faces = {
    'red wall (x=-2, facing +x)': (np.abs(P[:, 0] + 2) < 1e-3) & (N[:, 0] > 0.9),
    'white wall (x=+2, facing -x)': (np.abs(P[:, 0] - 2) < 1e-3) & (N[:, 0] < -0.9),
    'street (|x| < 2)': (np.abs(P[:, 1]) < 1e-3) & (N[:, 1] > 0.9) & (np.abs(P[:, 0]) < 2),
}
sun_dir = np.array([0.5, -0.6, -0.3]) / np.linalg.norm([0.5, -0.6, -0.3])
sun = np.array([6.0, 5.5, 5.0])
rng = np.random.default_rng(0)
path = mi.load_dict({'type': 'path', 'max_depth': -1})
sky_only = mi.load_dict({'type': 'path', 'max_depth': 1})
for name, mask in faces.items():
    chosen = rng.choice(np.flatnonzero(mask & (np.abs(P[:, 2]) < 15)), args.per_face,
                        replace=False)
    K = args.rays
    p = np.repeat(P[chosen], K, axis=0)
    n = np.repeat(N[chosen], K, axis=0)
    frame = mi.Frame3f(mi.Vector3f(n.T.astype(np.float32)))
    u = rng.random((2, len(p))).astype(np.float32)
    d = frame.to_world(mi.warp.square_to_cosine_hemisphere(mi.Point2f(*u)))
    origin = mi.Point3f((p + 1e-3 * n).T.astype(np.float32))
    ray = mi.Ray3f(origin, d)
    sampler = mi.load_dict({'type': 'independent'})
    sampler.seed(7, len(p))
    Li = np.asarray(path.sample(scene, sampler, ray)[0].numpy()).T.reshape(-1, K, 3).mean(1)
    sampler.seed(8, len(p))
    Ls = np.asarray(sky_only.sample(scene, sampler, ray)[0].numpy()).T.reshape(-1, K, 3).mean(1)
    # The sun: its irradiance times the cosine, where its shadow ray is free.
    cos = np.maximum(N[chosen] @ -sun_dir, 0.0)
    shadow = mi.Ray3f(mi.Point3f((P[chosen] + 1e-3 * N[chosen]).T.astype(np.float32)),
                      mi.Vector3f(np.tile(-sun_dir, (len(chosen), 1)).T.astype(np.float32)))
    lit = ~np.asarray(scene.ray_test(shadow).numpy())
    a = albedo[chosen]
    true_direct = a / np.pi * (sun * (cos * lit)[:, None]) + a * Ls
    true_total = a / np.pi * (sun * (cos * lit)[:, None]) + a * Li
    pcb_total, pcb_direct = total[chosen], direct[chosen]
    mean = lambda x: x.mean(0)  # noqa: E731
    print(f'{name}: {len(chosen)} surfels, {K} rays each')
    print('  direct   pcb', np.round(mean(pcb_direct), 4), ' truth', np.round(mean(true_direct), 4),
          ' pcb/truth - 1 %', np.round(100 * (mean(pcb_direct) / mean(true_direct) - 1), 2))
    ind_pcb, ind_true = mean(pcb_total - pcb_direct), mean(true_total - true_direct)
    print('  indirect pcb', np.round(ind_pcb, 4), ' truth', np.round(ind_true, 4),
          ' pcb/truth - 1 %', np.round(100 * (ind_pcb / ind_true - 1), 2))
    print('  total    pcb/truth - 1 %', np.round(100 * (mean(pcb_total) / mean(true_total) - 1), 2),
          flush=True)
    # The gathers at these surfels of the converged light, over pi, against what the
    # truth's rays hit (their radiance less the sky's).
    device = cloud.device()
    index = mi.UInt32(chosen.astype(np.uint32))
    gp, gn = dr.gather(mi.Point3f, device.positions, index), dr.gather(mi.Vector3f, device.normals, index)
    rotation = index_rotation(index)
    octree = np.asarray(gather(device, gp, gn, integrator.gather_settings, radiance=solution.radiance,
                               sh_power=solution.sh_power, rotation=rotation).radiance.numpy()).T
    brute = np.asarray(reference_gather(device, gp, gn, integrator.gather_settings,
                                        radiance=solution.radiance, rotation=rotation).radiance.numpy()).T
    hit = Li - Ls
    for label, g in (('octree gather', octree), ('reference_gather', brute)):
        print(f'  {label:<16} / pi against the rays\' hits: %',
              np.round(100 * (mean(g) / np.pi / mean(hit) - 1), 2))
    print('  (the hits hold the true light of what they hit; the gathers pcb\'s light of it)')
