<scene version="3.0.0">
    <!-- localshade check test scene: a diffuse sphere on a floor under a small square area
         light.  Mitsuba direct samples points on the emitter, so the reference is noisy (a
         measurable noise floor); the local model replaces the emitter by k x k point lights
         (model.area_light_points) and has no shadows. The independent sampler jitters pixel
         positions too. -->
    <default name="spp" value="16"/>
    <sensor type="perspective">
        <float name="fov" value="40"/>
        <transform name="to_world">
            <lookat origin="0, 3, 5" target="0, 0.4, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm">
            <integer name="width" value="32"/>
            <integer name="height" value="32"/>
        </film>
    </sensor>
    <shape type="rectangle" id="lamp">
        <transform name="to_world">
            <rotate x="1" angle="90"/>
            <scale value="0.4"/>
            <translate x="0.5" y="3" z="0.5"/>
        </transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0, 0, 0"/></bsdf>
        <emitter type="area"><rgb name="radiance" value="40, 40, 40"/></emitter>
    </shape>
    <shape type="sphere" id="ball">
        <point name="center" x="0" y="0.7" z="0"/>
        <float name="radius" value="0.7"/>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.7, 0.3, 0.2"/></bsdf>
    </shape>
    <shape type="rectangle" id="floor">
        <transform name="to_world">
            <rotate x="1" angle="-90"/>
            <scale value="3"/>
        </transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.5, 0.5, 0.5"/></bsdf>
    </shape>
</scene>
