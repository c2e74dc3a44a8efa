<scene version="3.0.0">
<!-- The paper's box, open at the front, lit only by a point light under
     the ceiling and a spot light aimed down at the floor: a diffuse sphere
     and a glossy one (the point light's highlight). -->
<integrator type="path"><integer name="max_depth" value="-1"/></integrator>
<shape type="rectangle"><transform name="to_world"><matrix value="1 0 0 0 0 0 1 -1 0 -1 0 0 0 0 0 1"/></transform><bsdf type="diffuse"><rgb name="reflectance" value="0.7,0.7,0.7"/></bsdf></shape>
<shape type="rectangle"><transform name="to_world"><matrix value="1 0 0 0 0 0 -1 1 0 1 0 0 0 0 0 1"/></transform><bsdf type="diffuse"><rgb name="reflectance" value="0.7,0.7,0.7"/></bsdf></shape>
<shape type="rectangle"><transform name="to_world"><matrix value="1 0 0 0 0 1 0 0 0 0 1 -1 0 0 0 1"/></transform><bsdf type="diffuse"><rgb name="reflectance" value="0.7,0.7,0.7"/></bsdf></shape>
<shape type="rectangle"><transform name="to_world"><matrix value="0 0 1 -1 0 1 0 0 -1 0 0 0 0 0 0 1"/></transform><bsdf type="diffuse"><rgb name="reflectance" value="0.63,0.065,0.05"/></bsdf></shape>
<shape type="rectangle"><transform name="to_world"><matrix value="0 0 -1 1 0 1 0 0 1 0 0 0 0 0 0 1"/></transform><bsdf type="diffuse"><rgb name="reflectance" value="0.14,0.45,0.091"/></bsdf></shape>
<shape type="sphere"><point name="center" x="-0.4" y="-0.65" z="-0.3"/><float name="radius" value="0.35"/><bsdf type="diffuse"><rgb name="reflectance" value="0.5,0.5,0.9"/></bsdf></shape>
<shape type="sphere"><point name="center" x="0.45" y="-0.7" z="-0.45"/><float name="radius" value="0.3"/><bsdf type="roughconductor"><string name="material" value="none"/><float name="alpha" value="0.15"/><rgb name="specular_reflectance" value="0.9,0.8,0.6"/></bsdf></shape>
<emitter type="point"><point name="position" x="0" y="0.8" z="-0.2"/><rgb name="intensity" value="1.2,1.1,1.0"/></emitter>
<emitter type="spot"><transform name="to_world"><lookat origin="0.7,0.9,0.6" target="-0.2,-1,-0.5" up="0,1,0"/></transform><rgb name="intensity" value="5,5,6"/><float name="cutoff_angle" value="25"/><float name="beam_width" value="15"/></emitter>
<sensor type="perspective"><float name="fov" value="40"/><transform name="to_world"><lookat origin="0,0,3.4" target="0,0,-0.2" up="0,1,0"/></transform><sampler type="independent"><integer name="sample_count" value="1024"/></sampler><film type="hdrfilm"><integer name="width" value="96"/><integer name="height" value="96"/><rfilter type="box"/></film></sensor>
</scene>
