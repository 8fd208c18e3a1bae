<scene version="3.0.0">
    <!-- An open-front room [-1, 1]^3 with white floor, ceiling and back wall, red and
         green side walls, as in the Cornell box; included by several scenes. -->
    <bsdf type="diffuse" id="room_white"><rgb name="reflectance" value="0.8, 0.78, 0.75"/></bsdf>
    <bsdf type="diffuse" id="room_red"><rgb name="reflectance" value="0.6, 0.05, 0.05"/></bsdf>
    <bsdf type="diffuse" id="room_green"><rgb name="reflectance" value="0.1, 0.45, 0.08"/></bsdf>
    <shape type="rectangle" id="room_floor">
        <transform name="to_world"><rotate x="1" angle="-90"/><translate y="-1"/></transform>
        <ref id="room_white"/>
    </shape>
    <shape type="rectangle" id="room_ceiling">
        <transform name="to_world"><rotate x="1" angle="90"/><translate y="1"/></transform>
        <ref id="room_white"/>
    </shape>
    <shape type="rectangle" id="room_back">
        <transform name="to_world"><translate z="-1"/></transform>
        <ref id="room_white"/>
    </shape>
    <shape type="rectangle" id="room_left">
        <transform name="to_world"><rotate y="1" angle="90"/><translate x="-1"/></transform>
        <ref id="room_red"/>
    </shape>
    <shape type="rectangle" id="room_right">
        <transform name="to_world"><rotate y="1" angle="-90"/><translate x="1"/></transform>
        <ref id="room_green"/>
    </shape>
</scene>
