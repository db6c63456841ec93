<?xml version="1.0" encoding="utf-8"?>
<!-- nan_light: a point light at x = $x (default nan; also try inf).  Bad input: every command
     exits 2 with one line naming emitter 'bulb' and its 'position'.  Parameters: $x. -->
<scene version="3.0.0">
    <default name="x" value="nan"/>
    <sensor type="perspective">
        <transform name="to_world">
            <lookat origin="0, -4, 3" target="0, 0, 0" up="0, 0, 1"/>
        </transform>
        <film type="hdrfilm">
            <integer name="width" value="16"/>
            <integer name="height" value="16"/>
        </film>
    </sensor>
    <emitter type="point" id="bulb">
        <point name="position" x="$x" y="0" z="2"/>
        <rgb name="intensity" value="10"/>
    </emitter>
    <shape type="sphere" id="ball"/>
</scene>
