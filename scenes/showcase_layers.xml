<!-- Showcase: layered materials side by side (`cargo run --release -- report`).
     Left to right: coated gold; a tinted varnish over a checkerboard base;
     three layers (clear coat over a tinted coat over copper); a coat over
     Mitsuba's own roughconductor (reached through lamina's external callbacks);
     a smooth coat over Lambert. -->
<scene version="3.0.0">
    <default name="spp" value="32"/>
    <default name="res" value="64"/>
    <default name="width" value="320"/>
    <default name="seed" value="0"/>

    <integrator type="path">
        <integer name="max_depth" value="4"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="60"/>
        <transform name="to_world">
            <lookat origin="0, 1.0, 4.0" target="0, 0.5, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="independent">
            <integer name="sample_count" value="$spp"/>
            <integer name="seed" value="$seed"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="$width"/>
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
        <point name="center" value="-2.0, 0.5, 0"/>
        <float name="radius" value="0.45"/>
        <bsdf type="roughcoating">
            <float name="alpha" value="0.05"/>
            <string name="distribution" value="ggx"/>
            <bsdf type="torrancesparrow">
                <string name="material" value="Au"/>
                <float name="alpha" value="0.25"/>
                <string name="distribution" value="ggx"/>
            </bsdf>
        </bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" value="-1.0, 0.5, 0"/>
        <float name="radius" value="0.45"/>
        <bsdf type="roughcoating">
            <float name="alpha" value="0.1"/>
            <rgb name="sigma_a" value="0.1, 0.6, 1.6"/>
            <float name="thickness" value="0.5"/>
            <bsdf type="lambert">
                <texture type="checkerboard" name="reflectance">
                    <rgb name="color0" value="0.9, 0.9, 0.85"/>
                    <rgb name="color1" value="0.25, 0.2, 0.15"/>
                    <transform name="to_uv"><scale x="8" y="4"/></transform>
                </texture>
            </bsdf>
        </bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" value="0.0, 0.5, 0"/>
        <float name="radius" value="0.45"/>
        <bsdf type="roughcoating">
            <float name="alpha" value="0.03"/>
            <float name="int_ior" value="1.5"/>
            <bsdf type="roughcoating">
                <float name="alpha" value="0.2"/>
                <float name="int_ior" value="1.7"/>
                <float name="ext_ior" value="1.5"/>
                <rgb name="sigma_a" value="1.2, 0.3, 0.1"/>
                <bsdf type="torrancesparrow">
                    <string name="material" value="Cu"/>
                    <float name="alpha" value="0.3"/>
                </bsdf>
            </bsdf>
        </bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" value="1.0, 0.5, 0"/>
        <float name="radius" value="0.45"/>
        <bsdf type="roughcoating">
            <float name="alpha" value="0.02"/>
            <string name="distribution" value="ggx"/>
            <bsdf type="roughconductor">
                <string name="material" value="Al"/>
                <float name="alpha" value="0.4"/>
            </bsdf>
        </bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" value="2.0, 0.5, 0"/>
        <float name="radius" value="0.45"/>
        <bsdf type="coating">
            <bsdf type="lambert">
                <rgb name="reflectance" value="0.6, 0.05, 0.05"/>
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
