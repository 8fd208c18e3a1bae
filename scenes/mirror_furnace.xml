<scene version="3.0.0">
    <!-- A mirror furnace: a closed box of five inward-facing diffuse walls of albedo a,
         each an area emitter of radiance 1, and one perfect mirror (reflectance 1, no
         emission) for the sixth. Unfolded about the mirror it is a closed 4 x 2 x 2 box of
         such walls, so the radiance on every diffuse wall is exactly 1 / (1 - a) at
         max_depth -1 (10 at a = 0.9): light between the walls passes the mirror. The
         camera sees the mirror and three walls. -->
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
        <float name="fov" value="80"/>
        <transform name="to_world">
            <lookat origin="-0.6, -0.3, 0.5" target="1, 0.2, -0.4" up="0, 1, 0"/>
        </transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm">
            <integer name="width" value="$res"/>
            <integer name="height" value="$res"/>
            <rfilter type="box"/>
        </film>
    </sensor>

    <bsdf type="diffuse" id="wall"><float name="reflectance" value="$albedo"/></bsdf>
    <shape type="rectangle">  <!-- floor, y = -1 -->
        <transform name="to_world"><rotate x="1" angle="-90"/><translate y="-1"/></transform>
        <ref id="wall"/><emitter type="area"><rgb name="radiance" value="1, 1, 1"/></emitter>
    </shape>
    <shape type="rectangle">  <!-- ceiling, y = 1 -->
        <transform name="to_world"><rotate x="1" angle="90"/><translate y="1"/></transform>
        <ref id="wall"/><emitter type="area"><rgb name="radiance" value="1, 1, 1"/></emitter>
    </shape>
    <shape type="rectangle">  <!-- back, z = -1 -->
        <transform name="to_world"><translate z="-1"/></transform>
        <ref id="wall"/><emitter type="area"><rgb name="radiance" value="1, 1, 1"/></emitter>
    </shape>
    <shape type="rectangle">  <!-- front, z = 1 -->
        <transform name="to_world"><rotate y="1" angle="180"/><translate z="1"/></transform>
        <ref id="wall"/><emitter type="area"><rgb name="radiance" value="1, 1, 1"/></emitter>
    </shape>
    <shape type="rectangle">  <!-- left, x = -1 -->
        <transform name="to_world"><rotate y="1" angle="90"/><translate x="-1"/></transform>
        <ref id="wall"/><emitter type="area"><rgb name="radiance" value="1, 1, 1"/></emitter>
    </shape>
    <shape type="rectangle">  <!-- the mirror, x = 1 -->
        <transform name="to_world"><rotate y="1" angle="-90"/><translate x="1"/></transform>
        <bsdf type="conductor"><string name="material" value="none"/></bsdf>
    </shape>
</scene>
