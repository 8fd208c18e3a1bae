<scene version="3.0.0">
    <!-- A street between two long houses, a red one and a white one, under a low sun and a
         blue sky: the street and the red house's wall lie in the red house's shadow; the
         sun lights a strip 0.8 m tall at the top of the white house's wall, whose bounce
         and the sky's light the street, over many bounces between the walls (red: albedo
         0.7). A sharp shadow line on a wall across the street from the one that gathers it;
         found by a probe that nobody tuned for (docs/RESULTS.md, 2026-12-24). -->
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
        <float name="fov" value="60"/>
        <transform name="to_world"><lookat origin="0, 1.7, 18" target="0, 3, 0" up="0, 1, 0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm"><integer name="width" value="$res"/><integer name="height" value="$res"/><rfilter type="$rfilter"/></film>
    </sensor>
    <bsdf type="diffuse" id="white"><rgb name="reflectance" value="0.75"/></bsdf>
    <bsdf type="diffuse" id="red"><rgb name="reflectance" value="0.7, 0.15, 0.1"/></bsdf>
    <emitter type="directional">
        <vector name="direction" x="0.5" y="-0.6" z="-0.3"/>
        <rgb name="irradiance" value="6, 5.5, 5"/>
    </emitter>
    <emitter type="constant"><rgb name="radiance" value="0.3, 0.4, 0.6"/></emitter>
    <!-- The ground, 80 m square; the red house (x -8..-2) and the white one (x 2..8), 40 m long. -->
    <shape type="rectangle">
        <transform name="to_world"><scale x="40" y="40"/><rotate x="1" angle="-90"/></transform>
        <ref id="white"/>
    </shape>
    <shape type="cube">
        <transform name="to_world"><scale x="3" y="8" z="20"/><translate x="-5" y="8"/></transform>
        <ref id="red"/>
    </shape>
    <shape type="cube">
        <transform name="to_world"><scale x="3" y="6" z="20"/><translate x="5" y="6"/></transform>
        <ref id="white"/>
    </shape>
</scene>
