<?xml version="1.0" encoding="utf-8"?>
<!-- crop_window: a 64 × 48 film with a 24 × 16 crop window at (20, 14).  Both renderers render
     that window of the full image (not the whole view at the crop's size); a --resolution
     other than the crop's is refused.  Ladder exact.  Parameters: $spp. -->
<scene version="3.0.0">
    <default name="spp" value="1"/>
    <sensor type="perspective">
        <float name="fov" value="45"/>
        <transform name="to_world">
            <lookat origin="0, -4, 3" target="0, 0, 0.3" up="0, 0, 1"/>
        </transform>
        <sampler type="stratified">
            <integer name="sample_count" value="$spp"/>
            <boolean name="jitter" value="false"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="64"/>
            <integer name="height" value="48"/>
            <integer name="crop_offset_x" value="20"/>
            <integer name="crop_offset_y" value="14"/>
            <integer name="crop_width" value="24"/>
            <integer name="crop_height" value="16"/>
            <rfilter type="box"/>
        </film>
    </sensor>
    <emitter type="point" id="key">
        <point name="position" x="1" y="-1" z="3"/>
        <rgb name="intensity" value="20"/>
    </emitter>
    <shape type="sphere" id="ball">
        <point name="center" x="0" y="0" z="0.5"/>
        <float name="radius" value="0.5"/>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.2, 0.6, 0.3"/>
        </bsdf>
    </shape>
    <shape type="rectangle" id="floor">
        <transform name="to_world">
            <scale value="2"/>
        </transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.6, 0.5, 0.4"/>
        </bsdf>
    </shape>
</scene>
