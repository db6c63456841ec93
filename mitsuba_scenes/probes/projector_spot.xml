<?xml version="1.0" encoding="utf-8"?>
<!-- projector_spot: a `spot` with a `texture` (a slide projector) casting a checkerboard onto a
     phong floor and a diffuse sphere (which casts a shadow).  Mitsuba's spot multiplies its
     intensity by the texture at uv = ½ + ½·(x, y)/(z·tan cutoff) of the local direction; the
     local spot evaluates the same texture there: the ladder is exact (physical + shadows).
     Parameters: $spp. -->
<scene version="3.0.0">
    <default name="spp" value="1"/>

    <sensor type="perspective">
        <float name="fov" value="45"/>
        <transform name="to_world">
            <lookat origin="0, -5, 4" target="0, 0, 0" up="0, 0, 1"/>
        </transform>
        <sampler type="stratified">
            <integer name="sample_count" value="$spp"/>
            <boolean name="jitter" value="false"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="64"/>
            <integer name="height" value="48"/>
            <rfilter type="box"/>
        </film>
    </sensor>

    <emitter type="spot" id="projector">
        <rgb name="intensity" value="40"/>
        <float name="cutoff_angle" value="35"/>
        <float name="beam_width" value="25"/>
        <texture name="texture" type="checkerboard">
            <rgb name="color0" value="1.0, 0.9, 0.2"/>
            <rgb name="color1" value="0.1, 0.3, 1.0"/>
            <transform name="to_uv">
                <scale value="6"/>
            </transform>
        </texture>
        <transform name="to_world">
            <lookat origin="0.5, -1, 4" target="0, 0, 0" up="0, 1, 0"/>
        </transform>
    </emitter>

    <shape type="sphere" id="ball">
        <point name="center" x="0" y="0" z="0.5"/>
        <float name="radius" value="0.5"/>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.7, 0.7, 0.7"/>
        </bsdf>
    </shape>

    <shape type="rectangle" id="floor">
        <transform name="to_world">
            <scale value="4"/>
        </transform>
        <bsdf type="phong">
            <rgb name="diffuse_reflectance" value="0.5, 0.5, 0.5"/>
            <rgb name="specular_reflectance" value="0.3, 0.3, 0.3"/>
            <float name="exponent" value="30"/>
        </bsdf>
    </shape>
</scene>
