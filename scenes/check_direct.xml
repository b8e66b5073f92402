<!-- Renderer-level check of a BSDF (used by `lamina check`): the direct
     integrator with emitter sampling only (-D es=1 -D bs=0) and with BSDF
     sampling only (-D es=0 -D bs=1) must converge to the same image.
     `lamina check` replaces the BSDF between the bsdf markers. -->
<scene version="3.0.0">
    <default name="es" value="1"/>
    <default name="bs" value="0"/>
    <default name="spp" value="64"/>
    <default name="res" value="64"/>
    <default name="seed" value="0"/>

    <integrator type="direct">
        <integer name="emitter_samples" value="$es"/>
        <integer name="bsdf_samples" value="$bs"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="28"/>
        <transform name="to_world">
            <lookat origin="0, 0.8, 3.6" target="0, 0, 0" up="0, 1, 0"/>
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
        <rgb name="radiance" value="0.2, 0.25, 0.3"/>
    </emitter>

    <shape type="rectangle">
        <transform name="to_world">
            <scale value="1.2"/>
            <rotate x="1" angle="60"/>
            <translate value="0.6, 2.0, 1.5"/>
        </transform>
        <emitter type="area">
            <rgb name="radiance" value="3, 2.75, 2.5"/>
        </emitter>
    </shape>

    <shape type="sphere">
        <float name="radius" value="0.8"/>
        <!-- bsdf:begin -->
        <bsdf type="diffuse"/>
        <!-- bsdf:end -->
    </shape>
</scene>
