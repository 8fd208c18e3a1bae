<scene version="3.0.0">
    <!-- Objects on a ground plane under an HDR sky map with a sun
         (textures/sky.exr, made by scripts/make_scenes.py). -->
    <default name="res" value="256"/>
    <default name="spp" value="64"/>
    <default name="rfilter" value="gaussian"/>
    <default name="surfels" value="30000"/>
    <default name="max_depth" value="-1"/>

    <integrator type="pcb">
        <integer name="surfels" value="$surfels"/>
        <integer name="max_depth" value="$max_depth"/>
    </integrator>
    <include filename="include/outdoor_objects.xml"/>
    <emitter type="envmap"><string name="filename" value="textures/sky.exr"/></emitter>
</scene>
