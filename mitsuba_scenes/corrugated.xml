<?xml version="1.0" encoding="utf-8"?>
<!-- corrugated: "incorrect vertex normals — no variation in shade".
     A zig-zag (sawtooth) sheet, 6 ridges across x ∈ [-1, 1], ridge height 0.2, facets sloped
     ±50° (meshes/corrugated.ply).  Its vertex normals are the uniform average of the two
     facets meeting at every ridge and valley — and those all point straight up (+z).  A
     directional light from the side (in the x–z plane, 65° elevation) lights the two facet
     orientations very differently (cos 0.91 vs 0.26), but with the averaged normals
     Phong/Gouraud shading and Mitsuba's own smooth shading see a flat, evenly lit sheet:
     the corrugation is visible only in the silhouette.
     Flat shading (face normals) shows the facets; so does  param face_normals=true  in both
     renderers (Mitsuba drops the file's normals).  The local model's own averages
     (set vertex_normals=uniform|area|angle) give +z at every interior vertex too — the quads'
     diagonals alternate so both sides count equally — and tilt only the two edge columns
     x = ±1, which touch one facet.
     Parameters: $face_normals, $res, $spp. -->
<scene version="3.0.0">
    <default name="face_normals" value="false"/>
    <default name="res" value="160"/>
    <default name="spp" value="16"/>

    <integrator type="direct"/>

    <sensor type="perspective" id="camera">
        <float name="fov" value="45"/>
        <transform name="to_world">
            <lookat origin="0.6, -2.4, 2.4" target="0, 0, 0" up="0, 0, 1"/>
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

    <!-- the sheet: valleys at z = 0, ridges at z = 0.2, ridges along y -->
    <shape type="ply" id="sheet">
        <string name="filename" value="meshes/corrugated.ply"/>
        <boolean name="face_normals" value="$face_normals"/>
        <bsdf type="phong" id="sheet_phong">
            <rgb name="diffuse_reflectance" value="0.75, 0.75, 0.75"/>
            <rgb name="specular_reflectance" value="0.1, 0.1, 0.1"/>
            <float name="exponent" value="10"/>
        </bsdf>
    </shape>

    <!-- sunlight from the -x side at 65° elevation (steeper than the 50° facets, so no facet is
         in shadow: cos = 0.91 on the facets facing it, 0.26 on the others, 0.91 with the +z
         normals); direction = travel direction; irradiance in W/m² on a surface facing it -->
    <emitter type="directional" id="sun">
        <vector name="direction" x="0.4663" y="0" z="-1"/>
        <rgb name="irradiance" value="2.0"/>
    </emitter>
</scene>
