<scene version="3.0.0">
    <!-- localshade check test scene: a cube and a sphere on a floor, lit by a spot light and a
         directional "sun".  Two delta lights: the reference renders each alone and sums them
         (deterministic with the unjittered stratified sampler).  The textbook model departs
         from it by its hard spot cone, unnormalised lobe, missing specular cosine and
         clamped attenuation; the physical model by shadows and by the Phong lobe standing in for the box's
         rough plastic (Beckmann alpha 0.2 as n = 2/alpha^2 - 2 = 48, no Fresnel). -->
    <default name="spp" value="4"/>
    <sensor type="perspective">
        <float name="fov" value="45"/>
        <transform name="to_world">
            <lookat origin="3, 3.5, 4.5" target="0, 0.3, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="stratified">
            <integer name="sample_count" value="$spp"/>
            <boolean name="jitter" value="false"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="48"/>
            <integer name="height" value="32"/>
        </film>
    </sensor>
    <emitter type="spot" id="spot">
        <transform name="to_world">
            <lookat origin="-1, 4, 1" target="0, 0, 0" up="0, 1, 0"/>
        </transform>
        <rgb name="intensity" value="40, 36, 30"/>
        <float name="cutoff_angle" value="30"/>
        <float name="beam_width" value="20"/>
    </emitter>
    <emitter type="directional" id="sun">
        <vector name="direction" x="1" y="-2" z="-0.5"/>
        <rgb name="irradiance" value="0.8, 0.9, 1.0"/>
    </emitter>
    <shape type="cube" id="box">
        <transform name="to_world">
            <scale value="0.4"/>
            <rotate y="1" angle="30"/>
            <translate x="0.8" y="0.4" z="-0.3"/>
        </transform>
        <bsdf type="roughplastic">
            <rgb name="diffuse_reflectance" value="0.2, 0.4, 0.6"/>
            <float name="alpha" value="0.2"/>
        </bsdf>
    </shape>
    <shape type="sphere" id="ball">
        <point name="center" x="-0.6" y="0.5" z="0.4"/>
        <float name="radius" value="0.5"/>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.7, 0.5, 0.2"/></bsdf>
    </shape>
    <shape type="rectangle" id="floor">
        <transform name="to_world">
            <rotate x="1" angle="-90"/>
            <scale value="3"/>
        </transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.5, 0.5, 0.5"/></bsdf>
    </shape>
</scene>
