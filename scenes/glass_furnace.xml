<scene version="3.0.0">
    <!-- A glass furnace: the closed cube furnace (scenes/cube_furnace.xml: diffuse walls of
         albedo a, each an area emitter of radiance 1) with a glass sphere (index 1.5)
         inside. Glass neither absorbs nor emits, so the radiance is still exactly
         1 / (1 - a) everywhere at max_depth -1 (10 at a = 0.9); gathers must pass the
         sphere, refracted, to keep it. The camera sees the sphere before a corner. -->
    <default name="res" value="64"/>
    <default name="spp" value="16"/>
    <default name="surfels" value="200000"/>
    <default name="max_depth" value="-1"/>
    <default name="albedo" value="0.9"/>

    <integrator type="pcb">
        <integer name="surfels" value="$surfels"/>
        <integer name="max_depth" value="$max_depth"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="90"/>
        <transform name="to_world">
            <lookat origin="-0.5, -0.4, -0.3" target="1, 1, 1" up="0, 1, 0"/>
        </transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm">
            <integer name="width" value="$res"/>
            <integer name="height" value="$res"/>
            <rfilter type="box"/>
        </film>
    </sensor>

    <shape type="cube">
        <boolean name="flip_normals" value="true"/>
        <bsdf type="diffuse"><float name="reflectance" value="$albedo"/></bsdf>
        <emitter type="area"><rgb name="radiance" value="1, 1, 1"/></emitter>
    </shape>
    <shape type="sphere">
        <point name="center" x="0.3" y="0.2" z="0.3"/>
        <float name="radius" value="0.4"/>
        <bsdf type="dielectric"><float name="int_ior" value="1.5"/></bsdf>
    </shape>
</scene>
