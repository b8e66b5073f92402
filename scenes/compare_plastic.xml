<!-- Mitsuba's roughplastic (nonlinear = true, the closed form a coat over
     Lambert has) beside compare_coating.xml. Parameters: origin (camera; "0, 0.5, 4.2" for a grazing view of the floor and the sphere's rim), distribution, alpha, nonlinear. -->
<scene version="3.0.0">
    <default name="distribution" value="ggx"/>
    <default name="alpha" value="0.2"/>
    <default name="nonlinear" value="true"/>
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
        <bsdf type="roughplastic">
            <string name="distribution" value="$distribution"/>
            <float name="alpha" value="$alpha"/>
            <float name="int_ior" value="1.5"/>
            <boolean name="nonlinear" value="$nonlinear"/>
            <rgb name="diffuse_reflectance" value="0.2, 0.45, 0.8"/>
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
