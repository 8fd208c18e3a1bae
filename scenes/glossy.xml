<scene version="3.0.0">
    <!-- Glossy surfaces in the room: a rough gold sphere, a rough-plastic box and a
         rough-plastic floor panel, lit by the ceiling light. -->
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
    <shape type="sphere">
        <point name="center" x="-0.4" y="-0.6" z="0.1"/>
        <float name="radius" value="0.4"/>
        <bsdf type="roughconductor"><string name="material" value="Au"/><float name="alpha" value="0.25"/></bsdf>
    </shape>
    <shape type="cube">
        <transform name="to_world"><scale x="0.3" y="0.45" z="0.3"/><rotate y="1" angle="-20"/><translate x="0.45" y="-0.55" z="-0.3"/></transform>
        <bsdf type="roughplastic">
            <rgb name="diffuse_reflectance" value="0.1, 0.25, 0.6"/>
            <float name="alpha" value="0.15"/>
        </bsdf>
    </shape>
    <shape type="rectangle">
        <transform name="to_world"><scale x="0.8" y="0.5"/><rotate x="1" angle="-90"/><translate y="-0.999" z="0.4"/></transform>
        <bsdf type="roughplastic">
            <rgb name="diffuse_reflectance" value="0.7, 0.6, 0.4"/>
            <float name="alpha" value="0.3"/>
        </bsdf>
    </shape>
</scene>
