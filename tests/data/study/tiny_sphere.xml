<!-- A tiny test scene for the study and report tests: a rough-plastic sphere over a floor, one point
     light.  Parameters: $alpha (the sphere's Beckmann roughness), $light_x (light position x). -->
<scene version="3.0.0">
    <default name="alpha" value="0.2"/>
    <default name="light_x" value="1.0"/>
    <default name="spp" value="4"/>
    <default name="res" value="16"/>

    <sensor type="perspective">
        <float name="fov" value="40"/>
        <transform name="to_world">
            <lookat origin="0, 0, 4" target="0, 0, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="stratified">
            <integer name="sample_count" value="$spp"/>
            <boolean name="jitter" value="false"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="$res"/>
            <integer name="height" value="$res"/>
            <rfilter type="box"/>
        </film>
    </sensor>

    <emitter type="point" id="key">
        <point name="position" value="$light_x, 2, 3"/>
        <rgb name="intensity" value="10"/>
    </emitter>

    <shape type="sphere" id="ball">
        <bsdf type="roughplastic">
            <rgb name="diffuse_reflectance" value="0.5, 0.3, 0.2"/>
            <float name="alpha" value="$alpha"/>
        </bsdf>
    </shape>

    <shape type="rectangle" id="floor">
        <transform name="to_world">
            <scale value="3"/>
            <translate value="0, 0, -1.2"/>
        </transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.4"/>
        </bsdf>
    </shape>
</scene>
