<?xml version="1.0" encoding="utf-8"?>
<!-- glossy_sphere: the Phong specular lobe (R·V)^n and the seed's "simple metal" vs "simple plastic".
     Two smooth-normal mesh spheres with the project's energy-normalised `phong` BSDF
     (f = ρd/π + ρs(n+2)/(2π)cosⁿα), one point light:
       left  `metal`   : Kd small and Ks tinted by the material colour (gold) — "ks and kd share
                         material colour";
       right `plastic` : Kd red, Ks white — "simple plastic: ks is white".
     Sweep the exponent n ∈ {1, 10, 100, 1000} with  param exponent=N  (localshade option param).
     The `phong` BSDF is registered by localshade's runtime: load this file through localshade
     (plain `mitsuba` does not know the plugin).
     Parameters: $exponent, $segments (8…128: meshes/uvsphere_$segments.ply), $spp. -->
<scene version="3.0.0">
    <default name="exponent" value="100"/>
    <default name="segments" value="64"/>
    <default name="spp" value="16"/>

    <integrator type="direct"/>

    <sensor type="perspective" id="camera">
        <float name="fov" value="45"/>
        <transform name="to_world">
            <lookat origin="0, 0, 6" target="0, 0, 0" up="0, 1, 0"/>
        </transform>
        <!-- stratified without jitter: the sample positions do not depend on the seed, so two
             reference seeds differ only by float round-off (a deterministic noise floor) -->
        <sampler type="stratified">
            <integer name="sample_count" value="$spp"/>
            <boolean name="jitter" value="false"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="256"/>
            <integer name="height" value="128"/>
            <rfilter type="box"/>
        </film>
    </sensor>

    <!-- simple metal: Kd + Ks <= 1 per channel (no energy-conservation warning) -->
    <shape type="ply" id="metal">
        <string name="filename" value="meshes/uvsphere_$segments.ply"/>
        <transform name="to_world">
            <translate x="-1.15"/>
        </transform>
        <bsdf type="phong" id="gold_phong">
            <rgb name="diffuse_reflectance" value="0.08, 0.06, 0.02"/>
            <rgb name="specular_reflectance" value="0.85, 0.65, 0.25"/>
            <float name="exponent" value="$exponent"/>
        </bsdf>
    </shape>

    <!-- simple plastic -->
    <shape type="ply" id="plastic">
        <string name="filename" value="meshes/uvsphere_$segments.ply"/>
        <transform name="to_world">
            <translate x="1.15"/>
        </transform>
        <bsdf type="phong" id="red_plastic">
            <rgb name="diffuse_reflectance" value="0.6, 0.08, 0.08"/>
            <rgb name="specular_reflectance" value="0.3, 0.3, 0.3"/>
            <float name="exponent" value="$exponent"/>
        </bsdf>
    </shape>

    <!-- point light above and in front; intensity in W/sr -->
    <emitter type="point" id="key">
        <point name="position" x="1.0" y="3.0" z="5.0"/>
        <rgb name="intensity" value="60.0"/>
    </emitter>
</scene>
