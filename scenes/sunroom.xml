<scene version="3.0.0">
    <!-- A closed room lit by the sun and a blue-grey sky through a window opening in its
         right wall, with a table on thin legs and a ball: most of its light is the sun
         patch on the floor (straight light edges) and its bounce. Found by a probe that
         nobody tuned for (docs/RESULTS.md, 2026-12-18). -->
    <default name="res" value="64"/>
    <default name="spp" value="16"/>
    <default name="rfilter" value="gaussian"/>
    <default name="surfels" value="20000"/>
    <default name="max_depth" value="-1"/>
    <integrator type="pcb">
        <integer name="surfels" value="$surfels"/>
        <integer name="max_depth" value="$max_depth"/>
    </integrator>
    <sensor type="perspective">
        <float name="fov" value="75"/>
        <transform name="to_world"><lookat origin="-1.8, 0.3, 1.8" target="0.5, -0.4, -0.5" up="0, 1, 0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm"><integer name="width" value="$res"/><integer name="height" value="$res"/><rfilter type="$rfilter"/></film>
    </sensor>
    <bsdf type="diffuse" id="white"><rgb name="reflectance" value="0.8, 0.8, 0.8"/></bsdf>
    <bsdf type="diffuse" id="wood"><rgb name="reflectance" value="0.6, 0.42, 0.25"/></bsdf>
    <bsdf type="diffuse" id="green"><rgb name="reflectance" value="0.2, 0.6, 0.25"/></bsdf>
    <bsdf type="diffuse" id="blue"><rgb name="reflectance" value="0.1, 0.2, 0.7"/></bsdf>
    <emitter type="directional"><vector name="direction" x="-1" y="-0.7" z="0.3"/><rgb name="irradiance" value="12, 11, 9"/></emitter>
    <emitter type="constant"><rgb name="radiance" value="0.4, 0.5, 0.7"/></emitter>
    <shape type="rectangle" id="floor">
        <transform name="to_world"><scale x="2" y="2"/><rotate x="1" angle="-90"/><translate x="0" y="-1" z="0"/></transform>
        <ref id="wood"/>
    </shape>
    <shape type="rectangle" id="ceiling">
        <transform name="to_world"><scale x="2" y="2"/><rotate x="1" angle="90"/><translate x="0" y="1" z="0"/></transform>
        <ref id="white"/>
    </shape>
    <shape type="rectangle" id="back">
        <transform name="to_world"><scale x="2" y="1"/><translate x="0" y="0" z="-2"/></transform>
        <ref id="green"/>
    </shape>
    <shape type="rectangle" id="front">
        <transform name="to_world"><scale x="2" y="1"/><rotate y="1" angle="180"/><translate x="0" y="0" z="2"/></transform>
        <ref id="white"/>
    </shape>
    <shape type="rectangle" id="left">
        <transform name="to_world"><scale x="2" y="1"/><rotate y="1" angle="90"/><translate x="-2" y="0" z="0"/></transform>
        <ref id="white"/>
    </shape>
    <shape type="rectangle" id="right_below">
        <transform name="to_world"><scale x="2" y="0.4"/><rotate y="1" angle="-90"/><translate x="2" y="-0.6" z="0"/></transform>
        <ref id="white"/>
    </shape>
    <shape type="rectangle" id="right_above">
        <transform name="to_world"><scale x="2" y="0.2"/><rotate y="1" angle="-90"/><translate x="2" y="0.8" z="0"/></transform>
        <ref id="white"/>
    </shape>
    <shape type="rectangle" id="right_back">
        <transform name="to_world"><scale x="0.7" y="0.4"/><rotate y="1" angle="-90"/><translate x="2" y="0.2" z="-1.3"/></transform>
        <ref id="white"/>
    </shape>
    <shape type="rectangle" id="right_front">
        <transform name="to_world"><scale x="0.7" y="0.4"/><rotate y="1" angle="-90"/><translate x="2" y="0.2" z="1.3"/></transform>
        <ref id="white"/>
    </shape>
    <shape type="cube" id="table_top">
        <transform name="to_world"><scale x="0.6" y="0.03" z="0.4"/><translate x="-0.6" y="-0.25" z="-0.5"/></transform>
        <ref id="white"/>
    </shape>
    <shape type="cube" id="leg0">
        <transform name="to_world"><scale x="0.03" y="0.36" z="0.03"/><translate x="-1.15" y="-0.64" z="-0.85"/></transform>
        <ref id="white"/>
    </shape>
    <shape type="cube" id="leg1">
        <transform name="to_world"><scale x="0.03" y="0.36" z="0.03"/><translate x="-1.15" y="-0.64" z="-0.15000000000000002"/></transform>
        <ref id="white"/>
    </shape>
    <shape type="cube" id="leg2">
        <transform name="to_world"><scale x="0.03" y="0.36" z="0.03"/><translate x="-0.04999999999999993" y="-0.64" z="-0.85"/></transform>
        <ref id="white"/>
    </shape>
    <shape type="cube" id="leg3">
        <transform name="to_world"><scale x="0.03" y="0.36" z="0.03"/><translate x="-0.04999999999999993" y="-0.64" z="-0.15000000000000002"/></transform>
        <ref id="white"/>
    </shape>
    <shape type="sphere" id="ball">
        <point name="center" x="0.9" y="-0.7" z="-1.2"/><float name="radius" value="0.3"/>
        <ref id="blue"/>
    </shape>
</scene>
