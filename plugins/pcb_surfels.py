"""The ``pcb_surfels`` integrator: renders the surfel point cloud itself (a check)."""

import drjit as dr
import mitsuba as mi

from mi_pcb.raycast import raycast_octree
from mi_pcb.cloud_cache import default_folder as default_cache_folder
from mi_pcb.scene_cloud import SceneCloud, warn_ignored_bake_settings
from mi_pcb.settings import BakeSettings


class PcbSurfelsIntegrator(mi.SamplingIntegrator):
    r"""
    .. _integrator-pcb_surfels:

    Surfel ray-caster (:monospace:`pcb_surfels`)
    --------------------------------------------

    .. pluginparameters::

     * - surfels
       - |int|
       - Target number of surfels of the point cloud. (Default: 200000)

     * - surfel_mode
       - |string|
       - ``area`` (stratified over all shapes by area) or ``camera`` (every surface
         crossed by rays through the sensor's enlarged frustum). (Default: ``area``)

     * - leaf_size
       - |int|
       - Most surfels per octree leaf. (Default: 8)

     * - light_samples
       - |int|
       - Emitter samples per surfel for its direct light. (Default: 16)

     * - frustum_scale
       - |float|
       - ``camera`` mode: enlargement of the sensor frustum per image axis. (Default: 1.5)

     * - seed
       - |int|
       - Seed of the surfels' light samples. (Default: 0)

     * - radius_scale
       - |float|
       - Discs are intersected with their radius times this factor, which closes the
         gaps between neighbouring discs (their areas stay as baked). (Default: 1.5)

     * - point_cloud
       - |string|
       - A ``.npz`` file written by ``PointCloud.save`` to render instead of baking.
         (Default: none, bake the scene)

     * - force_point_cloud
       - |bool|
       - Render with ``point_cloud`` even when it was baked for another scene (its
         file records the scene's content key; a mismatch is refused). (Default: no)

     * - cache
       - |string|
       - As for ``pcb``: folder of baked clouds keyed by the scene's content; empty
         turns it off. (Default: ``$MI_PCB_CACHE``, else ``~/.cache/mi_pcb``)

     * - hide_emitters
       - |bool|
       - Hide emitters seen directly (surfels show black there, the environment is
         not shown). (Default: no)

    Each camera ray is intersected with the surfel discs by walking the flat octree in
    one Dr.Jit loop per lane; the pixel shows the nearest surfel's emission plus its
    outgoing direct radiance. Rays that hit no disc show the environment emitter.
    This is the checking renderer of the point cloud: it should agree with ``path`` at
    ``max_depth=2`` (direct light only) up to the cloud's resolution.
    """

    def __init__(self, props):
        super().__init__(props)
        self.settings = BakeSettings.from_properties(props)
        self.radius_scale = float(props.get('radius_scale', 1.5))
        if not 1.0 <= self.radius_scale <= 4.0:
            raise ValueError(f"mi_pcb: parameter 'radius_scale' must lie in [1, 4] "
                             f"(got {self.radius_scale})")
        self.point_cloud = str(props.get('point_cloud', ''))
        self.cache = str(props.get('cache', default_cache_folder()))
        self.force_point_cloud = bool(props.get('force_point_cloud', False))
        warn_ignored_bake_settings(props, BakeSettings.names())
        self.hide_emitters = bool(props.get('hide_emitters', False))
        self.clouds = SceneCloud(self.settings, self.point_cloud, self.cache,
                                 self.force_point_cloud)
        self.timings = {}

    def render(self, scene, sensor=0, seed=0, spp=0, develop=True, evaluate=True):
        # Bake before tracing the camera kernel (render re-enters itself once).
        cloud = self.clouds.get(scene)
        self.timings = dict(cloud.timings)
        self.cloud = cloud.device()
        return super().render(scene, sensor, seed, spp, develop, evaluate)

    def sample(self, scene, sampler, ray, medium=None, active=True):
        cloud = self.cloud
        _, index, _ = raycast_octree(cloud, ray.o, ray.d, 0.0, ray.maxt,
                                     self.radius_scale, active)
        hit = active & (index != 0xFFFFFFFF)
        L = dr.gather(mi.Color3f, cloud.radiance, index, hit)
        if not self.hide_emitters:
            L += dr.gather(mi.Color3f, cloud.emission, index, hit)
            env = scene.environment()
            if env is not None:
                si = dr.zeros(mi.SurfaceInteraction3f)
                si.wi = -ray.d
                L += dr.select(active & ~hit, env.eval(si, active & ~hit), 0.0)
        return L, active, []

    def aov_names(self):
        return []

    def to_string(self):
        fields = dict(self.settings.to_dict(), radius_scale=self.radius_scale,
                      point_cloud=self.point_cloud, hide_emitters=self.hide_emitters)
        body = ',\n'.join(f'  {k} = {v!r}' for k, v in fields.items())
        return f'PcbSurfelsIntegrator[\n{body}\n]'


mi.register_integrator('pcb_surfels', lambda props: PcbSurfelsIntegrator(props))
