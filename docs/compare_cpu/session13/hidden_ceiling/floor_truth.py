import sys, numpy as np
import sys; sys.path.insert(0, '/work/main')
import mi_pcb, mitsuba as mi, drjit as dr
mi.set_variant('llvm_ad_rgb')
scene = mi.load_file('/work/main/scenes/bleeding_room.xml', res=16)
integ = mi.load_dict({'type': 'path', 'max_depth': -1})
rng = np.random.default_rng(7)
P, D = 8192, 128
x = rng.uniform(-2, 2, P); z = rng.uniform(-2, 2, P)
# keep points off the block's footprint roughly: skip none (block occludes a bit; fine, same for pcb? no) -> drop points within 0.6 of block centre
keep = (x - 0.6) ** 2 + (z + 0.8) ** 2 > 0.6 ** 2
x, z = x[keep], z[keep]; P = len(x)
N = P * D
sampler = mi.load_dict({'type': 'independent'}); sampler.seed(3, N)
u = rng.random((N, 2))
r = np.sqrt(u[:, 0]); phi = 2 * np.pi * u[:, 1]
d = np.stack([r * np.cos(phi), np.sqrt(1 - u[:, 0]), r * np.sin(phi)], 1)
o = np.stack([np.repeat(x, D), np.full(N, -1.0 + 1e-4), np.repeat(z, D)], 1)
ray = mi.RayDifferential3f(mi.Point3f(o.T.astype(np.float32)), mi.Vector3f(d.T.astype(np.float32)))
L, valid, _ = integ.sample(scene, sampler, ray, None, True)
L = np.array(mi.Color3f(L)).reshape(3, P, D) if False else np.stack([np.array(c) for c in (L[0], L[1], L[2])]).reshape(3, P, D)
Lin = L.mean(2).mean(1)
print('floor (off the block) outgoing radiance = albedo x mean incident:', np.round(np.array([0.85, 0.08, 0.05]) * Lin, 5))
