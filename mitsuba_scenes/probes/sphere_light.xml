<?xml version="1.0" encoding="utf-8"?>
<!-- sphere_light: a small spherical area light (radius 0.08, radiance 4) over a diffuse floor.
     The local stand-in is one isotropic point at the centre with I = L·π r² (a sphere's
     projected area is π r² from every direction); shadow rays stop at the sphere's surface.
     Within 0.2 % (l1) of a 256-spp reference; recorded as a departure (approximate: no penumbra).
     Parameters: $spp. -->
<scene version="3.0.0">
    <default name="spp" value="1"/>
    <sensor type="perspective">
        <float name="fov" value="45"/>
        <transform name="to_world">
            <lookat origin="0, -4, 3" target="0, 0, 0" up="0, 0, 1"/>
        </transform>
        <sampler type="independent">
            <integer name="sample_count" value="$spp"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="48"/>
            <integer name="height" value="48"/>
            <rfilter type="box"/>
        </film>
    </sensor>
    <shape type="sphere" id="bulb">
        <point name="center" x="0.3" y="0.2" z="1.0"/>
        <float name="radius" value="0.08"/>
        <emitter type="area">
            <rgb name="radiance" value="4"/>
        </emitter>
    </shape>
    <shape type="rectangle" id="floor">
        <transform name="to_world">
            <scale value="2"/>
        </transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.8, 0.8, 0.8"/>
        </bsdf>
    </shape>
</scene>
