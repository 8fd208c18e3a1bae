<scene version="3.0.0">
    <!-- The camera of the room scenes: the Cornell box's view. -->
    <sensor type="perspective">
        <float name="fov" value="39.3077"/>
        <transform name="to_world"><lookat origin="0, 0, 3.9" target="0, 0, 0" up="0, 1, 0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm">
            <integer name="width" value="$res"/>
            <integer name="height" value="$res"/>
            <rfilter type="$rfilter"/>
        </film>
    </sensor>
</scene>
