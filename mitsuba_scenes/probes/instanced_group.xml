<?xml version="1.0" encoding="utf-8"?>
<!-- instanced_group: one shape group (a phong-plastic PLY sphere and a diffuse analytic sphere)
     placed three times by `instance` (identity, rotated + scaled, translated), over a diffuse
     floor, one point light.  The local model shades the shapes inside the group with their own
     materials at each instance's transform: the ladder is exact (physical + shadows).
     Parameters: $spp, $segments (meshes/uvsphere_$segments.ply). -->
<scene version="3.0.0">
    <default name="spp" value="1"/>
    <default name="segments" value="16"/>

    <sensor type="perspective">
        <float name="fov" value="50"/>
        <transform name="to_world">
            <lookat origin="0, -7, 4" target="0, 0, 0.5" up="0, 0, 1"/>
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

    <emitter type="point" id="key">
        <point name="position" x="2" y="-3" z="5"/>
        <rgb name="intensity" value="80"/>
    </emitter>

    <shape type="shapegroup" id="pair">
        <shape type="ply" id="glossy_ball">
            <string name="filename" value="../meshes/uvsphere_$segments.ply"/>
            <transform name="to_world">
                <scale value="0.6"/>
                <translate z="0.6"/>
            </transform>
            <bsdf type="phong">
                <rgb name="diffuse_reflectance" value="0.6, 0.1, 0.1"/>
                <rgb name="specular_reflectance" value="0.3, 0.3, 0.3"/>
                <float name="exponent" value="40"/>
            </bsdf>
        </shape>
        <shape type="sphere" id="matte_ball">
            <point name="center" x="1.0" y="0" z="0.3"/>
            <float name="radius" value="0.3"/>
            <bsdf type="diffuse">
                <rgb name="reflectance" value="0.2, 0.7, 0.3"/>
            </bsdf>
        </shape>
    </shape>

    <shape type="instance" id="first">
        <ref id="pair"/>
    </shape>
    <shape type="instance" id="second">
        <ref id="pair"/>
        <transform name="to_world">
            <rotate z="1" angle="60"/>
            <scale value="0.8"/>
            <translate x="-2" y="1"/>
        </transform>
    </shape>
    <shape type="instance" id="third">
        <ref id="pair"/>
        <transform name="to_world">
            <rotate z="1" angle="-120"/>
            <translate x="2" y="1.5"/>
        </transform>
    </shape>

    <shape type="rectangle" id="floor">
        <transform name="to_world">
            <scale value="5"/>
        </transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.5, 0.5, 0.5"/>
        </bsdf>
    </shape>
</scene>
