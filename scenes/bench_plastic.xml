<!-- lamina bench: Mitsuba's roughplastic (nonlinear, the closed form a coat over
     Lambert has) on every surface, beside bench_coating.xml. Parameters:
     distribution, alpha, spp, res, seed, origin (the camera). -->
<scene version="3.0.0">
    <default name="distribution" value="ggx"/>
    <default name="alpha" value="0.2"/>
    <default name="spp" value="32"/>
    <default name="res" value="128"/>
    <default name="seed" value="0"/>
    <!-- the camera; lamina bench's grazing view sets "0, 0.3, 3.4" -->
    <default name="origin" value="0, 1.6, 3.4"/>

    <integrator type="path">
        <integer name="max_depth" value="5"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="28"/>
        <transform name="to_world">
            <lookat origin="$origin" target="0, 0.5, 0" up="0, 1, 0"/>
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

    <bsdf type="roughplastic" id="material">
        <string name="distribution" value="$distribution"/>
        <float name="alpha" value="$alpha"/>
        <float name="int_ior" value="1.5"/>
        <boolean name="nonlinear" value="true"/>
        <rgb name="diffuse_reflectance" value="0.2, 0.45, 0.8"/>
    </bsdf>

    <shape type="sphere">
        <point name="center" value="0, 0.5, 0"/>
        <float name="radius" value="0.5"/>
        <ref id="material"/>
    </shape>

    <shape type="rectangle">
        <transform name="to_world">
            <rotate x="1" angle="-90"/>
            <scale value="3"/>
        </transform>
        <ref id="material"/>
    </shape>
</scene>
