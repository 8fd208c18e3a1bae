<scene version="3.0.0">
<default name="res" value="64"/><default name="spp" value="16"/><default name="max_depth" value="-1"/><default name="msa" value="0.03"/><default name="surf" value="0"/>
<integrator type="pcb"><integer name="max_depth" value="$max_depth"/><float name="max_solid_angle" value="$msa"/><integer name="surfels" value="$surf"/></integrator>
<sensor type="perspective"><float name="fov" value="70"/>
<transform name="to_world"><lookat origin="1.2, 0, 1.9" target="0.6, -0.3, -1" up="0, 1, 0"/></transform>
<sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
<film type="hdrfilm"><integer name="width" value="$res"/><integer name="height" value="$res"/><rfilter type="gaussian"/></film></sensor>
<bsdf type="diffuse" id="white"><rgb name="reflectance" value="0.75"/></bsdf>
<bsdf type="diffuse" id="red"><rgb name="reflectance" value="0.7, 0.15, 0.1"/></bsdf>
<bsdf type="diffuse" id="green"><rgb name="reflectance" value="0.15, 0.6, 0.2"/></bsdf>
<shape type="rectangle" id="floor"><transform name="to_world"><scale x="2" y="2"/><rotate x="1" angle="-90"/><translate y="-1"/></transform><ref id="white"/></shape>
<shape type="rectangle" id="ceiling"><transform name="to_world"><scale x="2" y="2"/><rotate x="1" angle="90"/><translate y="1"/></transform><ref id="white"/></shape>
<shape type="rectangle" id="back"><transform name="to_world"><scale x="2" y="1"/><translate z="-2"/></transform><ref id="white"/></shape>
<shape type="rectangle" id="front"><transform name="to_world"><scale x="2" y="1"/><rotate y="1" angle="180"/><translate z="2"/></transform><ref id="white"/></shape>
<shape type="rectangle" id="left"><transform name="to_world"><scale x="2" y="1"/><rotate y="1" angle="90"/><translate x="-2"/></transform><ref id="red"/></shape>
<shape type="rectangle" id="right"><transform name="to_world"><scale x="2" y="1"/><rotate y="1" angle="-90"/><translate x="2"/></transform><ref id="green"/></shape>
<shape type="rectangle" id="light"><transform name="to_world"><scale x="0.25" y="0.25"/><rotate x="1" angle="90"/><translate x="-1.3" y="0.999"/></transform><ref id="white"/><emitter type="area"><rgb name="radiance" value="30"/></emitter></shape>
<shape type="rectangle" id="partition"><transform name="to_world"><scale x="2" y="0.875"/><rotate y="1" angle="90"/><translate x="-0.3" y="-0.125"/></transform><ref id="white"/></shape>
</scene>
