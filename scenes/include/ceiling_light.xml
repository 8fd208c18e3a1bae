<scene version="3.0.0">
    <!-- The Cornell box's ceiling light. -->
    <shape type="rectangle" id="ceiling_light">
        <transform name="to_world"><scale x="0.23" y="0.19"/><rotate x="1" angle="90"/><translate y="0.99"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.8, 0.78, 0.75"/></bsdf>
        <emitter type="area"><rgb name="radiance" value="18.387, 13.9873, 6.75357"/></emitter>
    </shape>
</scene>
