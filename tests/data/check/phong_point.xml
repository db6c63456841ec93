<scene version="3.0.0">
    <!-- localshade check test scene: a glossy `phong` sphere (localshade's BSDF) on a diffuse floor, one point light.
         stratified sampler without jitter: pixel sample positions are fixed, so the reference
         with one delta light is deterministic (its noise floor is ~0) and the physical local
         model with shadows must reproduce it to float precision. -->
    <default name="spp" value="4"/>
    <default name="res" value="32"/>
    <sensor type="perspective">
        <float name="fov" value="40"/>
        <transform name="to_world">
            <lookat origin="0, 3, 5" target="0, 0.4, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="stratified">
            <integer name="sample_count" value="$spp"/>
            <boolean name="jitter" value="false"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="$res"/>
            <integer name="height" value="$res"/>
        </film>
    </sensor>
    <emitter type="point" id="key">
        <point name="position" x="2" y="4" z="2"/>
        <rgb name="intensity" value="30, 30, 30"/>
    </emitter>
    <shape type="sphere" id="ball">
        <point name="center" x="0" y="0.7" z="0"/>
        <float name="radius" value="0.7"/>
        <bsdf type="phong">
            <rgb name="diffuse_reflectance" value="0.6, 0.25, 0.15"/>
            <rgb name="specular_reflectance" value="0.3, 0.3, 0.3"/>
            <float name="exponent" value="40"/>
        </bsdf>
    </shape>
    <shape type="rectangle" id="floor">
        <transform name="to_world">
            <rotate x="1" angle="-90"/>
            <scale value="3"/>
        </transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.5, 0.5, 0.5"/></bsdf>
    </shape>
</scene>
