<?xml version="1.0" encoding="utf-8"?>
<!-- t_junction: "problems at shared vertices — shared by right polygons and not by one on left,
     and hence discontinuity".
     A flat panel of three triangles (meshes/t_junction.ply): a big one on the left, L(-1.5,0)
     P0(0,-1) P1(0,1), and two small ones on the right, P0 R(1.5,0) M and M R P1, sharing the
     T-vertex M(0,0) — on the big triangle's edge P0–P1 but not one of its vertices.  A point
     light hangs 0.35 above M, so the lighting at M is far brighter than at P0 and P1: with
     Gouraud shading the small triangles are bright at M while the big triangle's edge, which
     only interpolates P0 and P1, stays dark — a visible crease along x = 0.  Phong shading and
     the reference are continuous (all normals are +z, the panel is flat).
     Parameters: $light_height, $res, $spp. -->
<scene version="3.0.0">
    <default name="light_height" value="0.35"/>
    <default name="res" value="160"/>
    <default name="spp" value="16"/>

    <integrator type="direct"/>

    <sensor type="perspective" id="camera">
        <float name="fov" value="45"/>
        <transform name="to_world">
            <lookat origin="0, -2.6, 3.2" target="0, 0, 0" up="0, 0, 1"/>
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

    <!-- the panel lies in the plane z = 0, facing +z -->
    <shape type="ply" id="panel">
        <string name="filename" value="meshes/t_junction.ply"/>
        <bsdf type="phong" id="panel_phong">
            <rgb name="diffuse_reflectance" value="0.7, 0.65, 0.55"/>
            <rgb name="specular_reflectance" value="0.2, 0.2, 0.2"/>
            <float name="exponent" value="20"/>
        </bsdf>
    </shape>

    <!-- point light right above the T-vertex M = (0, 0, 0); intensity in W/sr -->
    <emitter type="point" id="lamp">
        <point name="position" x="0" y="0" z="$light_height"/>
        <rgb name="intensity" value="0.5"/>
    </emitter>
</scene>
