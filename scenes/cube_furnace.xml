<scene version="3.0.0">
    <!-- A closed cube furnace: the inside of a cube (flip_normals), diffuse of albedo a,
         every face an area emitter of radiance 1. Everywhere inside, the radiance is
         exactly 1 / (1 - a) at max_depth -1 (100 at a = 0.99), and 1 + a + ... + a^(d-1)
         at max_depth d (Mitsuba's: d = 1 sees the emitter only; 2.9701 at d = 3). The
         camera looks into a corner: its edges and corners, where a point cloud can leak,
         fill the view. -->
    <default name="res" value="64"/>
    <default name="spp" value="16"/>
    <default name="surfels" value="200000"/>
    <default name="max_depth" value="-1"/>
    <default name="albedo" value="0.99"/>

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
</scene>
