<!-- A clear coat over gold: -D base=torrancesparrow (a lamina base, one Rust
     evaluation) or -D base=roughconductor (Mitsuba's own, reached through the
     external callbacks). The two must render alike. -->
<scene version="3.0.0">
    <default name="base" value="torrancesparrow"/>
    <default name="sampling" value="local"/>
    <default name="origin" value="0, 1.4, 4.2"/>
    <default name="spp" value="32"/>
    <default name="res" value="64"/>
    <default name="seed" value="0"/>

    <integrator type="path">
        <integer name="max_depth" value="4"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="30"/>
        <transform name="to_world">
            <lookat origin="$origin" target="0, 0.45, 0" up="0, 1, 0"/>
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
        <rgb name="radiance" value="0.35, 0.4, 0.5"/>
    </emitter>
    <emitter type="directional">
        <vector name="direction" value="-0.6, -1, -0.4"/>
        <rgb name="irradiance" value="2.5, 2.4, 2.2"/>
    </emitter>

    <shape type="sphere">
        <point name="center" value="0, 0.5, 0"/>
        <float name="radius" value="0.5"/>
        <bsdf type="roughcoating">
            <string name="distribution" value="ggx"/>
            <float name="alpha" value="0.05"/>
            <string name="sampling" value="$sampling"/>
            <bsdf type="$base">
                <string name="distribution" value="ggx"/>
                <float name="alpha" value="0.2"/>
                <string name="material" value="Au"/>
            </bsdf>
        </bsdf>
    </shape>

    <shape type="rectangle">
        <transform name="to_world">
            <rotate x="1" angle="-90"/>
            <scale value="3"/>
        </transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.4"/>
        </bsdf>
    </shape>
</scene>
