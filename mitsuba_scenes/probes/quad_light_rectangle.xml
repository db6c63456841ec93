<?xml version="1.0" encoding="utf-8"?>
<!-- quad_light_rectangle: a 0.8 × 0.5 quad area light (radiance 4) as a rectangle,
     tilted over a diffuse floor with a sphere.  The local stand-ins are placed by area over the
     emitter (k = 1: its centroid and normal; k > 1: k² equal-area cells), so this scene and
     quad_light_obj.xml give the same local image.  An area light is a
     named departure (approximate), never exact.  Parameters: $spp. -->
<scene version="3.0.0">
    <default name="spp" value="1"/>
    <sensor type="perspective">
        <float name="fov" value="45"/>
        <transform name="to_world">
            <lookat origin="0, -5, 3.5" target="0, 0, 0.3" up="0, 0, 1"/>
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
    <shape type="rectangle" id="panel">
        <transform name="to_world">
            <scale x="0.4" y="0.25" z="1"/>
            <rotate x="1" angle="160"/>
            <translate x="0.2" y="0.1" z="1.6"/>
        </transform>
        <emitter type="area">
            <rgb name="radiance" value="4"/>
        </emitter>
    </shape>
    <shape type="sphere" id="ball">
        <point name="center" x="0" y="0" z="0.4"/>
        <float name="radius" value="0.4"/>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.6, 0.6, 0.6"/>
        </bsdf>
    </shape>
    <shape type="rectangle" id="floor">
        <transform name="to_world">
            <scale value="3"/>
        </transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.8, 0.8, 0.8"/>
        </bsdf>
    </shape>
</scene>
