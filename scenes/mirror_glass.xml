<scene version="3.0.0">
    <!-- Mirror and glass among diffuse walls: a mirror on the back wall, a glass sphere
         and a white box; the camera sees the room through both. -->
    <default name="res" value="256"/>
    <default name="spp" value="64"/>
    <default name="rfilter" value="gaussian"/>
    <default name="surfels" value="30000"/>
    <default name="max_depth" value="-1"/>

    <integrator type="pcb">
        <integer name="surfels" value="$surfels"/>
        <integer name="max_depth" value="$max_depth"/>
    </integrator>
    <include filename="include/camera.xml"/>
    <include filename="include/room.xml"/>
    <include filename="include/ceiling_light.xml"/>
    <shape type="rectangle">
        <transform name="to_world"><scale x="0.55" y="0.45"/><translate x="-0.2" y="0.05" z="-0.995"/></transform>
        <bsdf type="conductor"><string name="material" value="none"/></bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" x="0.35" y="-0.6" z="0.3"/>
        <float name="radius" value="0.4"/>
        <bsdf type="dielectric"><float name="int_ior" value="1.5"/></bsdf>
    </shape>
    <shape type="cube">
        <transform name="to_world"><scale x="0.25" y="0.4" z="0.25"/><rotate y="1" angle="25"/><translate x="-0.45" y="-0.6" z="-0.3"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.8, 0.78, 0.75"/></bsdf>
    </shape>
</scene>
