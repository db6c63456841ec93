<?xml version="1.0" encoding="utf-8"?>
<!-- grazing_plane: "perspective distortion — interpolation is in screen space and hence
     foreshortening takes place".
     A long floor (8 × 20 units) seen at a grazing angle, made of only $grid × $grid quads
     (meshes/plane_grid_$grid.ply: grid = 1, 2, 4, 8, 16), lit by a point light 0.8 above a mesh
     vertex.  The lighting varies strongly from vertex to vertex, so Gouraud colours interpolated
     in screen space (set interpolation=affine) over-weight the far vertices: the lit vertex's
     light spreads much further towards the camera than with perspective-correct
     interpolation; finer grids shrink the difference ("finer polygons can help").  A
     checkerboard albedo (Mitsuba texture, always looked up at the hit point, i.e.
     perspective-correct) shows the foreshortening itself; set $check_dark equal to
     $check_light (e.g. param check_dark=0.7) for a plain albedo that isolates the lighting.
     Parameters: $grid, $check_dark, $check_light, $res, $spp. -->
<scene version="3.0.0">
    <default name="grid" value="4"/>
    <default name="check_dark" value="0.35"/>
    <default name="check_light" value="0.75"/>
    <default name="res" value="192"/>
    <default name="spp" value="16"/>

    <integrator type="direct"/>

    <sensor type="perspective" id="camera">
        <float name="fov" value="60"/>
        <transform name="to_world">
            <lookat origin="0, 1.0, 1.5" target="0, 0, -6" up="0, 1, 0"/>
        </transform>
        <!-- stratified without jitter: the sample positions do not depend on the seed, so two
             reference seeds differ only by float round-off (a deterministic noise floor) -->
        <sampler type="stratified">
            <integer name="sample_count" value="$spp"/>
            <boolean name="jitter" value="false"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="$res"/>
            <integer name="height" value="$res"/>
            <rfilter type="box"/>
        </film>
    </sensor>

    <!-- floor y = 0, x ∈ [-4, 4], z ∈ [-18.5, 1.5]; vertices every 8/grid in x, 20/grid in z -->
    <shape type="ply" id="floor">
        <string name="filename" value="meshes/plane_grid_$grid.ply"/>
        <transform name="to_world">
            <scale x="4" y="10" z="1"/>
            <rotate x="1" angle="-90"/>
            <translate x="0" y="0" z="-8.5"/>
        </transform>
        <bsdf type="diffuse" id="checker_floor">
            <texture type="checkerboard" name="reflectance">
                <rgb name="color0" value="$check_dark"/>
                <rgb name="color1" value="$check_light"/>
                <transform name="to_uv">
                    <scale x="4" y="10"/>
                </transform>
            </texture>
        </bsdf>
    </shape>

    <!-- point light 0.8 above the floor vertex (0, 0, -3.5) of the grid = 4 mesh; W/sr -->
    <emitter type="point" id="lamp">
        <point name="position" x="0.0" y="0.8" z="-3.5"/>
        <rgb name="intensity" value="4.0"/>
    </emitter>
</scene>
