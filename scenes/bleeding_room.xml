<scene version="3.0.0">
    <!-- A closed white room over a saturated red floor, lit by one ceiling panel: the
         walls and ceiling get much of their light as red bounce from the floor. -->
    <default name="res" value="256"/>
    <default name="spp" value="64"/>
    <default name="rfilter" value="gaussian"/>
    <default name="surfels" value="30000"/>
    <default name="max_depth" value="-1"/>

    <integrator type="pcb">
        <integer name="surfels" value="$surfels"/>
        <integer name="max_depth" value="$max_depth"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="70"/>
        <transform name="to_world">
            <lookat origin="0, 0.2, 1.8" target="0, -0.3, -1" up="0, 1, 0"/>
        </transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm">
            <integer name="width" value="$res"/>
            <integer name="height" value="$res"/>
            <rfilter type="$rfilter"/>
        </film>
    </sensor>

    <bsdf type="diffuse" id="white"><rgb name="reflectance" value="0.8, 0.8, 0.8"/></bsdf>
    <bsdf type="diffuse" id="red"><rgb name="reflectance" value="0.85, 0.08, 0.05"/></bsdf>
    <bsdf type="diffuse" id="blue"><rgb name="reflectance" value="0.1, 0.2, 0.7"/></bsdf>

    <!-- Room [-2, 2] x [-1, 1] x [-2, 2], every wall facing inwards. -->
    <shape type="rectangle" id="floor">
        <transform name="to_world"><scale x="2" y="2"/><rotate x="1" angle="-90"/><translate y="-1"/></transform>
        <ref id="red"/>
    </shape>
    <shape type="rectangle" id="ceiling">
        <transform name="to_world"><scale x="2" y="2"/><rotate x="1" angle="90"/><translate y="1"/></transform>
        <ref id="white"/>
    </shape>
    <shape type="rectangle" id="back">
        <transform name="to_world"><scale x="2" y="1"/><translate z="-2"/></transform>
        <ref id="white"/>
    </shape>
    <shape type="rectangle" id="front">
        <transform name="to_world"><scale x="2" y="1"/><rotate y="1" angle="180"/><translate z="2"/></transform>
        <ref id="white"/>
    </shape>
    <shape type="rectangle" id="left">
        <transform name="to_world"><scale x="2" y="1"/><rotate y="1" angle="90"/><translate x="-2"/></transform>
        <ref id="white"/>
    </shape>
    <shape type="rectangle" id="right">
        <transform name="to_world"><scale x="2" y="1"/><rotate y="1" angle="-90"/><translate x="2"/></transform>
        <ref id="white"/>
    </shape>
    <shape type="cube" id="block">
        <transform name="to_world"><scale x="0.35" y="0.5" z="0.35"/><rotate y="1" angle="25"/><translate x="0.6" y="-0.5" z="-0.8"/></transform>
        <ref id="blue"/>
    </shape>
    <shape type="rectangle" id="light">
        <transform name="to_world"><scale x="0.4" y="0.4"/><rotate x="1" angle="90"/><translate x="-0.5" y="0.99" z="-0.5"/></transform>
        <ref id="white"/>
        <emitter type="area"><rgb name="radiance" value="12, 11, 10"/></emitter>
    </shape>
</scene>
