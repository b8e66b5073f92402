<!-- White furnace (used by `lamina check`): a sphere under a constant
     emitter of radiance 1. A convex object scatters each ray once, so every
     pixel on the sphere is the BSDF's directional albedo at that angle and
     must not exceed 1. `lamina check` replaces the BSDF between the markers. -->
<scene version="3.0.0">
    <default name="spp" value="256"/>
    <default name="res" value="48"/>
    <default name="seed" value="0"/>

    <integrator type="path">
        <integer name="max_depth" value="64"/>
        <integer name="rr_depth" value="64"/>
    </integrator>

    <sensor type="orthographic">
        <transform name="to_world">
            <scale value="1.05"/>
            <lookat origin="0, 0, 4" target="0, 0, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="independent">
            <integer name="sample_count" value="$spp"/>
            <integer name="seed" value="$seed"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="$res"/>
            <integer name="height" value="$res"/>
            <string name="pixel_format" value="rgb"/>
            <rfilter type="box"/>
        </film>
    </sensor>

    <emitter type="constant">
        <rgb name="radiance" value="1, 1, 1"/>
    </emitter>

    <shape type="sphere">
        <float name="radius" value="1"/>
        <!-- bsdf:begin -->
        <bsdf type="diffuse"/>
        <!-- bsdf:end -->
    </shape>
</scene>
