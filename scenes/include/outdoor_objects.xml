<scene version="3.0.0">
    <!-- Objects on a ground plane, under an environment light (included by env_*). -->
    <sensor type="perspective">
        <float name="fov" value="45"/>
        <transform name="to_world"><lookat origin="3.2, 1.8, 3.2" target="0, 0.3, 0" up="0, 1, 0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm">
            <integer name="width" value="$res"/>
            <integer name="height" value="$res"/>
            <rfilter type="$rfilter"/>
        </film>
    </sensor>
    <shape type="rectangle">
        <transform name="to_world"><scale x="4" y="4"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.55, 0.5, 0.45"/></bsdf>
    </shape>
    <shape type="cube">
        <transform name="to_world"><scale x="0.5" y="0.5" z="0.5"/><translate x="-0.6" y="0.5" z="-0.3"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.75, 0.2, 0.1"/></bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" x="0.6" y="0.45" z="0.4"/>
        <float name="radius" value="0.45"/>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.8, 0.8, 0.8"/></bsdf>
    </shape>
    <shape type="cylinder">
        <point name="p0" x="0.2" y="0" z="-1.1"/>
        <point name="p1" x="0.2" y="1.2" z="-1.1"/>
        <float name="radius" value="0.25"/>
        <bsdf type="twosided"><bsdf type="diffuse"><rgb name="reflectance" value="0.2, 0.5, 0.7"/></bsdf></bsdf>
    </shape>
</scene>
