"""``mi-pcb frames``: one bake, many frames (an orbit of the camera, or every sensor of the
scene), rendered in this process or spread over the workers of a Ray cluster.

The cloud is baked once, by the driver; Ray workers receive it once through Ray's object
store (the ``.npz`` bytes of :meth:`PointCloud.save`) and render their share of the frames
with it, so every frame equals the one rendered in a single process. Ray is an optional
dependency (``pip install 'mi_pcb[ray]'``).
"""

import io
import math
import os
import time

import numpy as np


def orbit_matrices(sensor_matrix, centre, count):
    """`count` camera-to-world matrices (4x4) orbiting the camera's target about its up
    axis, the first one the camera's own. The target is the point of the view axis
    nearest to `centre` (the scene's bounding-box centre)."""
    m = np.asarray(sensor_matrix, np.float64)
    origin, up, forward = m[:3, 3], m[:3, 1], m[:3, 2]
    up = up / np.linalg.norm(up)
    forward = forward / np.linalg.norm(forward)
    target = origin + forward * max(float(np.dot(np.asarray(centre) - origin, forward)), 1e-6)
    out = []
    for k in range(count):
        angle = 2.0 * math.pi * k / count
        # Rodrigues' rotation about `up`, through the target.
        c, s = math.cos(angle), math.sin(angle)
        cross = np.array([[0, -up[2], up[1]], [up[2], 0, -up[0]], [-up[1], up[0], 0]])
        rotation = c * np.eye(3) + s * cross + (1 - c) * np.outer(up, up)
        step = np.eye(4)
        step[:3, :3] = rotation
        step[:3, 3] = target - rotation @ target
        out.append(step @ m)
    return out


def frame_name(k):
    return f'frame_{k:04d}.exr'


def _load(scene_file, defines):
    import mitsuba as mi
    scene = mi.load_file(scene_file, **defines)
    integrator = scene.integrator()
    if not hasattr(integrator, 'cloud_for'):
        raise ValueError(f"'{scene_file}': frames needs a pcb or pcb_surfels integrator "
                         f"(the scene has {integrator.class_name()})")
    return scene, integrator


def _render_frames(scene, integrator, views, spp, out_dir):
    """Renders each (k, camera matrix or sensor index) of `views` into out_dir."""
    import mitsuba as mi
    from .atomic_write import atomic_path
    written = []
    for k, view in views:
        sensor = 0
        if isinstance(view, int):
            sensor = view
        else:
            params = mi.traverse(scene.sensors()[0])
            params['to_world'] = mi.ScalarTransform4f(np.asarray(view, np.float32))
            params.update()
        image = mi.render(scene, sensor=sensor, integrator=integrator, spp=spp, seed=0)
        path = os.path.join(out_dir, frame_name(k))
        with atomic_path(path) as tmp:
            mi.Bitmap(image).write(tmp, mi.Bitmap.FileFormat.OpenEXR)
        written.append(path)
    return written


def _worker_frames(scene_file, defines, variant, cloud_bytes, views, spp, out_dir):
    """A Ray task: the scene loaded once, the driver's cloud pinned, its frames rendered."""
    import mi_pcb  # noqa: F401  (registers the plugins, picks libLLVM)
    import mitsuba as mi
    from .point_cloud import PointCloud
    mi.set_variant(variant)
    scene, integrator = _load(scene_file, defines)
    integrator.pin_cloud(scene, PointCloud.load(io.BytesIO(cloud_bytes)))
    return os.getpid(), _render_frames(scene, integrator, views, spp, out_dir)


def run_frames(scene_file, defines, out_dir, orbit=0, sensors=False, spp=0, workers=0,
               address=None, log=print):
    """Bakes once and renders the frames; returns the frame files written."""
    import mitsuba as mi
    from .point_cloud import PointCloud
    scene, integrator = _load(scene_file, defines)
    if sensors:
        views = list(enumerate(range(len(scene.sensors()))))
    else:
        matrix = np.array(scene.sensors()[0].world_transform().matrix.numpy())[..., 0]
        views = list(enumerate(orbit_matrices(matrix, scene.bbox().center(), orbit)))
    os.makedirs(out_dir, exist_ok=True)
    start = time.perf_counter()
    cloud = integrator.cloud_for(scene)
    if cloud is None:
        raise ValueError(f"'{scene_file}': no shape has any area: there is no point cloud "
                         "to share between frames")
    log(f'frames: {len(views)} views; cloud of {len(cloud)} surfels ready in '
        f'{time.perf_counter() - start:.2f} s' + (' (from the cache)'
                                                  if integrator.cloud_report()['source'] == 'cache'
                                                  else ''))
    integrator.pin_cloud(scene, cloud)
    if workers <= 0:
        written = _render_frames(scene, integrator, views, spp, out_dir)
        log(f'frames: rendered {len(written)} frames in this process')
        return written
    try:
        import ray
    except ImportError:
        raise RuntimeError("--workers needs Ray: pip install 'mi_pcb[ray]'") from None
    buffer = io.BytesIO()
    cloud.save(buffer)
    ray.init(address=address, num_cpus=None if address else workers,
             include_dashboard=False, log_to_driver=False, ignore_reinit_error=True)
    try:
        cloud_ref = ray.put(buffer.getvalue())   # shipped once, shared by every task
        task = ray.remote(_worker_frames)
        shares = [views[i::workers] for i in range(workers) if views[i::workers]]
        results = ray.get([task.remote(os.path.abspath(scene_file), defines, mi.variant(),
                                       cloud_ref, share, spp, os.path.abspath(out_dir))
                           for share in shares])
    finally:
        ray.shutdown()
    written = sorted(path for _, paths in results for path in paths)
    log(f'frames: rendered {len(written)} frames on {len({pid for pid, _ in results})} Ray '
        f'workers ({"cluster at " + address if address else "a local cluster"})')
    return written
