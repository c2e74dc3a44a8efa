<scene version="3.0.0">
<!-- The paper's box, open at the front, lit by a small rectangle under the
     ceiling: a smooth glass sphere (bk7) on the floor throwing a caustic,
     a diffuse sphere behind it seen through it, and a thin glass pane
     standing at the left. -->
<integrator type="path"><integer name="max_depth" value="-1"/></integrator>
<shape type="rectangle"><transform name="to_world"><matrix value="1 0 0 0 0 0 1 -1 0 -1 0 0 0 0 0 1"/></transform><bsdf type="diffuse"><rgb name="reflectance" value="0.7,0.7,0.7"/></bsdf></shape>
<shape type="rectangle"><transform name="to_world"><matrix value="1 0 0 0 0 0 -1 1 0 1 0 0 0 0 0 1"/></transform><bsdf type="diffuse"><rgb name="reflectance" value="0.7,0.7,0.7"/></bsdf></shape>
<shape type="rectangle"><transform name="to_world"><matrix value="1 0 0 0 0 1 0 0 0 0 1 -1 0 0 0 1"/></transform><bsdf type="diffuse"><rgb name="reflectance" value="0.7,0.7,0.7"/></bsdf></shape>
<shape type="rectangle"><transform name="to_world"><matrix value="0 0 1 -1 0 1 0 0 -1 0 0 0 0 0 0 1"/></transform><bsdf type="diffuse"><rgb name="reflectance" value="0.63,0.065,0.05"/></bsdf></shape>
<shape type="rectangle"><transform name="to_world"><matrix value="0 0 -1 1 0 1 0 0 1 0 0 0 0 0 0 1"/></transform><bsdf type="diffuse"><rgb name="reflectance" value="0.14,0.45,0.091"/></bsdf></shape>
<shape type="rectangle"><transform name="to_world"><matrix value="0.25 0 0 0 0 0 -0.25 0.999 0 0.25 0 -0.3 0 0 0 1"/></transform><bsdf type="diffuse"><rgb name="reflectance" value="0,0,0"/></bsdf><emitter type="area"><rgb name="radiance" value="14,13,12"/></emitter></shape>
<shape type="sphere"><point name="center" x="0.25" y="-0.62" z="-0.1"/><float name="radius" value="0.38"/><bsdf type="dielectric"><string name="int_ior" value="bk7"/></bsdf></shape>
<shape type="sphere"><point name="center" x="0.62" y="-0.72" z="-0.7"/><float name="radius" value="0.28"/><bsdf type="diffuse"><rgb name="reflectance" value="0.3,0.3,0.85"/></bsdf></shape>
<shape type="rectangle"><transform name="to_world"><matrix value="0 0 0.35 -0.55 0 0.45 0 -0.55 -0.35 0 0 -0.35 0 0 0 1"/></transform><bsdf type="thindielectric"><float name="int_ior" value="1.5"/></bsdf></shape>
<shape type="sphere"><point name="center" x="-0.75" y="-0.8" z="-0.6"/><float name="radius" value="0.2"/><bsdf type="diffuse"><rgb name="reflectance" value="0.8,0.6,0.2"/></bsdf></shape>
<sensor type="perspective"><float name="fov" value="40"/><transform name="to_world"><lookat origin="0,0,3.4" target="0,0,-0.2" up="0,1,0"/></transform><sampler type="independent"><integer name="sample_count" value="1024"/></sampler><film type="hdrfilm"><integer name="width" value="96"/><integer name="height" value="96"/><rfilter type="box"/></film></sensor>
</scene>
