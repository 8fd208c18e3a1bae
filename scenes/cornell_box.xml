<scene version="3.0.0">
    <!-- The Cornell box of mi.cornell_box(), rendered with point-based colour bleeding. -->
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
        <string name="fov_axis" value="smaller"/>
        <float name="near_clip" value="0.001"/>
        <float name="far_clip" value="100"/>
        <float name="fov" value="39.3077"/>
        <transform name="to_world"><matrix value="-1 0 0 0 0 1 0 0 0 0 -1 3.9 0 0 0 1"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm">
            <integer name="width" value="$res"/>
            <integer name="height" value="$res"/>
            <rfilter type="$rfilter"/>
        </film>
    </sensor>

    <bsdf type="diffuse" id="white"><rgb name="reflectance" value="0.885809, 0.698859, 0.666422"/></bsdf>
    <bsdf type="diffuse" id="green"><rgb name="reflectance" value="0.105421, 0.37798, 0.076425"/></bsdf>
    <bsdf type="diffuse" id="red"><rgb name="reflectance" value="0.570068, 0.0430135, 0.0443706"/></bsdf>

    <shape type="rectangle" id="light">
        <transform name="to_world"><matrix value="0.23 0 0 0 0 0 -0.19 0.99 0 0.19 0 0.01 0 0 0 1"/></transform>
        <ref id="white"/>
        <emitter type="area"><rgb name="radiance" value="18.387, 13.9873, 6.75357"/></emitter>
    </shape>
    <shape type="rectangle" id="floor">
        <transform name="to_world"><matrix value="1 0 0 0 0 0 1 -1 0 -1 0 0 0 0 0 1"/></transform>
        <ref id="white"/>
    </shape>
    <shape type="rectangle" id="ceiling">
        <transform name="to_world"><matrix value="1 0 0 0 0 0 -1 1 0 1 0 0 0 0 0 1"/></transform>
        <ref id="white"/>
    </shape>
    <shape type="rectangle" id="back">
        <transform name="to_world"><matrix value="1 0 0 0 0 1 0 0 0 0 1 -1 0 0 0 1"/></transform>
        <ref id="white"/>
    </shape>
    <shape type="rectangle" id="green-wall">
        <transform name="to_world"><matrix value="0 0 -1 1 0 1 0 0 1 0 0 0 0 0 0 1"/></transform>
        <ref id="green"/>
    </shape>
    <shape type="rectangle" id="red-wall">
        <transform name="to_world"><matrix value="0 0 1 -1 0 1 0 0 -1 0 0 0 0 0 0 1"/></transform>
        <ref id="red"/>
    </shape>
    <shape type="cube" id="small-box">
        <transform name="to_world"><matrix value="0.286891 0 -0.0877115 0.335 0 0.3 0 -0.7 0.0877115 0 0.286891 0.38 0 0 0 1"/></transform>
        <ref id="white"/>
    </shape>
    <shape type="cube" id="large-box">
        <transform name="to_world"><matrix value="0.28491 0 0.0939491 -0.33 0 0.61 0 -0.4 -0.0939491 0 0.28491 -0.28 0 0 0 1"/></transform>
        <ref id="white"/>
    </shape>
</scene>
