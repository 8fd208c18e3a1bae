<scene version="3.0.0">
<default name="res" value="64"/><default name="spp" value="16"/><default name="max_depth" value="-1"/>
<integrator type="pcb"><integer name="max_depth" value="$max_depth"/></integrator>
<sensor type="perspective"><float name="fov" value="60"/>
<transform name="to_world"><lookat origin="0, 1.7, 18" target="0, 3, 0" up="0, 1, 0"/></transform>
<sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
<film type="hdrfilm"><integer name="width" value="$res"/><integer name="height" value="$res"/><rfilter type="gaussian"/></film></sensor>
<bsdf type="diffuse" id="white"><rgb name="reflectance" value="0.75"/></bsdf>
<bsdf type="diffuse" id="red"><rgb name="reflectance" value="0.7, 0.15, 0.1"/></bsdf>
<bsdf type="diffuse" id="green"><rgb name="reflectance" value="0.15, 0.6, 0.2"/></bsdf>
<emitter type="directional"><vector name="direction" x="0.5" y="-0.6" z="-0.3"/><rgb name="irradiance" value="6, 5.5, 5"/></emitter>
<emitter type="constant"><rgb name="radiance" value="0.3, 0.4, 0.6"/></emitter>
<shape type="rectangle"><transform name="to_world"><scale x="40" y="40"/><rotate x="1" angle="-90"/></transform><ref id="white"/></shape>
<shape type="cube"><transform name="to_world"><scale x="3" y="8" z="20"/><translate x="-5" y="8"/></transform><ref id="red"/></shape>
<shape type="cube"><transform name="to_world"><scale x="3" y="6" z="20"/><translate x="5" y="6"/></transform><ref id="white"/></shape>
</scene>
