<?xml version="1.0" encoding="utf-8"?>
<!-- crop_window: a film crop window (8x8 at 4,4 of 16x16): honoured, or a named departure, never silence. -->
<scene version="3.0.0">
    <integrator type="direct"/>
    <sensor type="perspective">
        <float name="fov" value="40"/>
        <transform name="to_world">
            <lookat origin="0, 0, 4" target="0, 0, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="stratified">
            <integer name="sample_count" value="1"/>
            <boolean name="jitter" value="false"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="16"/>
            <integer name="height" value="16"/>
            <rfilter type="box"/>
            <integer name="crop_offset_x" value="4"/>
            <integer name="crop_offset_y" value="4"/>
            <integer name="crop_width" value="8"/>
            <integer name="crop_height" value="8"/>
        </film>
    </sensor>
    <emitter type="point" id="lamp">
        <point name="position" x="0.5" y="0.8" z="2"/>
        <rgb name="intensity" value="4, 4, 4"/>
    </emitter>
    <shape type="rectangle" id="quad">
        <bsdf type="diffuse" id="m"/>
    </shape>
</scene>
