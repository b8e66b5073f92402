<!-- Showcase: a roughcoating over a white Lambert base with a blue-absorbing
     layer; left to right the coat roughness grows (0.01, 0.05, 0.15, 0.3, 0.6)
     and the layer thickens (0, 0.25, 0.5, 1, 2). -->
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
        <point name="center" value="-2.0, 0.5, 0"/>
        <float name="radius" value="0.45"/>
        <bsdf type="roughcoating">
            <float name="alpha" value="0.01"/>
            <string name="distribution" value="ggx"/>
            <rgb name="sigma_a" value="0.2, 0.8, 1.5"/>
            <float name="thickness" value="0.0"/>
            <bsdf type="lambert"><rgb name="reflectance" value="0.85"/></bsdf>
        </bsdf>
    </shape>

    <shape type="sphere">
        <point name="center" value="-1.0, 0.5, 0"/>
        <float name="radius" value="0.45"/>
        <bsdf type="roughcoating">
            <float name="alpha" value="0.05"/>
            <string name="distribution" value="ggx"/>
            <rgb name="sigma_a" value="0.2, 0.8, 1.5"/>
            <float name="thickness" value="0.25"/>
            <bsdf type="lambert"><rgb name="reflectance" value="0.85"/></bsdf>
        </bsdf>
    </shape>

    <shape type="sphere">
        <point name="center" value="0.0, 0.5, 0"/>
        <float name="radius" value="0.45"/>
        <bsdf type="roughcoating">
            <float name="alpha" value="0.15"/>
            <string name="distribution" value="ggx"/>
            <rgb name="sigma_a" value="0.2, 0.8, 1.5"/>
            <float name="thickness" value="0.5"/>
            <bsdf type="lambert"><rgb name="reflectance" value="0.85"/></bsdf>
        </bsdf>
    </shape>

    <shape type="sphere">
        <point name="center" value="1.0, 0.5, 0"/>
        <float name="radius" value="0.45"/>
        <bsdf type="roughcoating">
            <float name="alpha" value="0.3"/>
            <string name="distribution" value="ggx"/>
            <rgb name="sigma_a" value="0.2, 0.8, 1.5"/>
            <float name="thickness" value="1.0"/>
            <bsdf type="lambert"><rgb name="reflectance" value="0.85"/></bsdf>
        </bsdf>
    </shape>

    <shape type="sphere">
        <point name="center" value="2.0, 0.5, 0"/>
        <float name="radius" value="0.45"/>
        <bsdf type="roughcoating">
            <float name="alpha" value="0.6"/>
            <string name="distribution" value="ggx"/>
            <rgb name="sigma_a" value="0.2, 0.8, 1.5"/>
            <float name="thickness" value="2.0"/>
            <bsdf type="lambert"><rgb name="reflectance" value="0.85"/></bsdf>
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
