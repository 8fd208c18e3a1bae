"""The ``pcb_surfels`` integrator: renders the surfel point cloud itself (a check)."""

import drjit as dr
import mitsuba as mi

from mi_pcb.raycast import NO_HIT, raycast_octree
from mi_pcb.cloud_cache import default_folder as default_cache_folder
from mi_pcb.parameters import read as read_parameters
from mi_pcb.parameters import to_string as parameters_string
from mi_pcb.parameters import with_parameter_rows
from mi_pcb.scene_cloud import CLOUD_METHODS, SceneCloud, warn_ignored_bake_settings
from mi_pcb.settings import BakeSettings


class PcbSurfelsIntegrator(mi.SamplingIntegrator):
    r"""
    .. _integrator-pcb_surfels:

    Surfel ray-caster (:monosp:`pcb_surfels`)
    -----------------------------------------

    .. pluginparameters::

    Each camera ray is intersected with the surfel discs by walking the flat octree in
    one Dr.Jit loop per lane; the pixel shows the nearest surfel's emission plus its
    outgoing direct radiance. Rays that hit no disc show the environment emitter.
    This is the checking renderer of the point cloud: it should agree with ``path`` at
    ``max_depth=2`` (direct light only) up to the cloud's resolution.

    .. tabs::

        .. code-tab::  xml

            <integrator type="pcb_surfels">
                <integer name="surfels" value="1000000"/>
            </integrator>

        .. code-tab:: python

            'type': 'pcb_surfels',
            'surfels': 1000000
    """

    def __init__(self, props):
        super().__init__(props)
        values = read_parameters(props, 'pcb_surfels',
                                 defaults={'cache': default_cache_folder()})
        self.parameters = values
        self.settings = BakeSettings(**{n: values[n] for n in BakeSettings.names()})
        self.radius_scale = values['radius_scale']
        self.hide_emitters = values['hide_emitters']
        warn_ignored_bake_settings(props, BakeSettings.names())
        self.clouds = SceneCloud(self.settings, values['point_cloud'], values['cache'],
                                 values['force_point_cloud'])
        self.timings = {}

    # The public side of the point cloud: cloud(), cloud_for(scene),
    # pin_cloud(scene, cloud), cloud_report() (mi_pcb.scene_cloud).
    cloud, cloud_for, pin_cloud, cloud_report = CLOUD_METHODS

    def render(self, scene, sensor=0, seed=0, spp=0, develop=True, evaluate=True):
        # Bake before tracing the camera kernel (render re-enters itself once); a scene
        # without shapes (or area) has no cloud: only its environment shows.
        self.cloud, self.timings = None, {}
        cloud = self.clouds.get(scene) if len(scene.shapes()) > 0 else None
        if cloud is not None:                  # None: no shape has any area
            self.timings = dict(cloud.timings)
            self.cloud = cloud.device()
        return super().render(scene, sensor, seed, spp, develop, evaluate)

    def sample(self, scene, sampler, ray, medium=None, active=True):
        cloud = self.cloud
        hit = dr.zeros(mi.Bool, dr.width(ray.o))
        L = dr.zeros(mi.Color3f, dr.width(ray.o))
        if cloud is not None:
            _, index, _ = raycast_octree(cloud, ray.o, ray.d, 0.0, ray.maxt,
                                         self.radius_scale, active)
            hit = active & (index != NO_HIT)
            L = dr.gather(mi.Color3f, cloud.radiance, index, hit)
            if not self.hide_emitters:
                L += dr.gather(mi.Color3f, cloud.emission, index, hit)
        if not self.hide_emitters:
            env = scene.environment()
            if env is not None:
                si = dr.zeros(mi.SurfaceInteraction3f)
                si.wi = -ray.d
                L += dr.select(active & ~hit, env.eval(si, active & ~hit), 0.0)
        return L, active, []

    def aov_names(self):
        return []

    def to_string(self):
        return parameters_string('PcbSurfelsIntegrator', self.parameters)


PcbSurfelsIntegrator.__doc__ = with_parameter_rows(PcbSurfelsIntegrator.__doc__,
                                                   'pcb_surfels')
mi.register_integrator('pcb_surfels', lambda props: PcbSurfelsIntegrator(props))
