<?xml version="1.0" encoding="utf-8"?>
<!-- area_room: a closed room lit by an area light — "point light source" as the textbook's
     only positional light, against a real luminaire with soft shadows.
     A Cornell-box-like room, the cube [-1, 1]³ of six inward-facing walls (meshes/
     plane_grid_$wall_grid.ply; red left wall, green right wall, the front wall behind the
     camera closes it), a tall box and a glossy sphere, lit by a 0.5 × 0.5 `rectangle` area
     emitter just under the ceiling facing down (shape `luminaire`, emitter `ceiling_light`,
     radiance 20 W/m²/sr).  The local model
     replaces the emitter by point lights with I(θ) = L·A·cosθ at the rectangle
     (set area_light_points=k: k×k stratified points; 1 = one point at the centre), so its
     shadows (with shadows=true) are hard where the reference's are soft; the reference's
     `direct` integrates over the emitter.  integrator=path adds the interreflection
     (colour bleeding) that no local model has — the room is closed so no light escapes.
     Parameters: $wall_grid (1, 2, 4, 8, 16 quads per wall side), $radiance, $res, $spp. -->
<scene version="3.0.0">
    <default name="wall_grid" value="4"/>
    <default name="radiance" value="20"/>
    <default name="res" value="192"/>
    <default name="spp" value="16"/>

    <integrator type="direct"/>

    <sensor type="perspective" id="camera">
        <float name="fov" value="78"/>
        <transform name="to_world">
            <lookat origin="0, 0, 0.97" target="0, -0.1, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="stratified">
            <integer name="sample_count" value="$spp"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="$res"/>
            <integer name="height" value="$res"/>
            <rfilter type="box"/>
        </film>
    </sensor>

    <bsdf type="diffuse" id="white">
        <rgb name="reflectance" value="0.75, 0.75, 0.75"/>
    </bsdf>
    <bsdf type="diffuse" id="red">
        <rgb name="reflectance" value="0.65, 0.08, 0.06"/>
    </bsdf>
    <bsdf type="diffuse" id="green">
        <rgb name="reflectance" value="0.12, 0.5, 0.1"/>
    </bsdf>

    <!-- floor: y = -1, facing +y -->
    <shape type="ply" id="floor">
        <string name="filename" value="meshes/plane_grid_$wall_grid.ply"/>
        <transform name="to_world">
            <rotate x="1" angle="-90"/>
            <translate y="-1"/>
        </transform>
        <ref id="white"/>
    </shape>

    <!-- ceiling: y = +1, facing -y -->
    <shape type="ply" id="ceiling">
        <string name="filename" value="meshes/plane_grid_$wall_grid.ply"/>
        <transform name="to_world">
            <rotate x="1" angle="90"/>
            <translate y="1"/>
        </transform>
        <ref id="white"/>
    </shape>

    <!-- back_wall: z = -1, facing +z -->
    <shape type="ply" id="back_wall">
        <string name="filename" value="meshes/plane_grid_$wall_grid.ply"/>
        <transform name="to_world">
            <translate z="-1"/>
        </transform>
        <ref id="white"/>
    </shape>

    <!-- front_wall: z = +1 (behind the camera), facing -z -->
    <shape type="ply" id="front_wall">
        <string name="filename" value="meshes/plane_grid_$wall_grid.ply"/>
        <transform name="to_world">
            <rotate y="1" angle="180"/>
            <translate z="1"/>
        </transform>
        <ref id="white"/>
    </shape>

    <!-- left_wall: x = -1, facing +x -->
    <shape type="ply" id="left_wall">
        <string name="filename" value="meshes/plane_grid_$wall_grid.ply"/>
        <transform name="to_world">
            <rotate y="1" angle="90"/>
            <translate x="-1"/>
        </transform>
        <ref id="red"/>
    </shape>

    <!-- right_wall: x = +1, facing -x -->
    <shape type="ply" id="right_wall">
        <string name="filename" value="meshes/plane_grid_$wall_grid.ply"/>
        <transform name="to_world">
            <rotate y="1" angle="-90"/>
            <translate x="1"/>
        </transform>
        <ref id="green"/>
    </shape>

    <!-- a tall box 0.5 × 0.9 × 0.5 standing on the floor, turned 20° about y -->
    <shape type="ply" id="tall_box">
        <string name="filename" value="meshes/cube.ply"/>
        <transform name="to_world">
            <scale x="0.25" y="0.45" z="0.25"/>
            <rotate y="1" angle="20"/>
            <translate x="-0.4" y="-0.55" z="-0.45"/>
        </transform>
        <ref id="white"/>
    </shape>

    <!-- a glossy sphere of radius 0.28 on the floor -->
    <shape type="ply" id="ball">
        <string name="filename" value="meshes/uvsphere_64.ply"/>
        <transform name="to_world">
            <scale value="0.28"/>
            <translate x="0.4" y="-0.72" z="-0.15"/>
        </transform>
        <bsdf type="phong" id="ball_plastic">
            <rgb name="diffuse_reflectance" value="0.55, 0.55, 0.6"/>
            <rgb name="specular_reflectance" value="0.3, 0.3, 0.3"/>
            <float name="exponent" value="50"/>
        </bsdf>
    </shape>

    <!-- the luminaire: a 0.5 × 0.5 rectangle at y = 0.99 facing down (rectangle normal +z →
         −y); one-sided radiance in W/m²/sr; black BSDF so it does not reflect -->
    <shape type="rectangle" id="luminaire">
        <transform name="to_world">
            <scale value="0.25"/>
            <rotate x="1" angle="90"/>
            <translate y="0.99"/>
        </transform>
        <bsdf type="diffuse" id="light_black">
            <rgb name="reflectance" value="0"/>
        </bsdf>
        <emitter type="area" id="ceiling_light">
            <rgb name="radiance" value="$radiance"/>
        </emitter>
    </shape>
</scene>
