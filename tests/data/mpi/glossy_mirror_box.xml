<!-- tests/mpi.rs: roughconductor_au with an ideal mirror sphere and a rough metal panel on the back wall, so that glossy lobe samples read specular values held by other ranks. -->
<scene version="3.0.0">
<integrator type="path"><integer name="max_depth" value="-1"/></integrator>
<shape type="rectangle"><transform name="to_world"><matrix value="1 0 0 0 0 0 1 -1 0 -1 0 0 0 0 0 1"/></transform><bsdf type="diffuse"><rgb name="reflectance" value="0.7,0.7,0.7"/></bsdf></shape>
<shape type="rectangle"><transform name="to_world"><matrix value="1 0 0 0 0 0 -1 1 0 1 0 0 0 0 0 1"/></transform><bsdf type="diffuse"><rgb name="reflectance" value="0.7,0.7,0.7"/></bsdf></shape>
<shape type="rectangle"><transform name="to_world"><matrix value="1 0 0 0 0 1 0 0 0 0 1 -1 0 0 0 1"/></transform><bsdf type="diffuse"><rgb name="reflectance" value="0.7,0.7,0.7"/></bsdf></shape>
<shape type="rectangle"><transform name="to_world"><matrix value="0 0 1 -1 0 1 0 0 -1 0 0 0 0 0 0 1"/></transform><bsdf type="diffuse"><rgb name="reflectance" value="0.63,0.065,0.05"/></bsdf></shape>
<shape type="rectangle"><transform name="to_world"><matrix value="0 0 -1 1 0 1 0 0 1 0 0 0 0 0 0 1"/></transform><bsdf type="diffuse"><rgb name="reflectance" value="0.14,0.45,0.091"/></bsdf></shape>
<shape type="sphere"><point name="center" x="0" y="0.7" z="-0.2"/><float name="radius" value="0.12"/><bsdf type="diffuse"><rgb name="reflectance" value="0,0,0"/></bsdf><emitter type="area"><rgb name="radiance" value="9,8.3,7.2"/></emitter></shape>
<shape type="sphere"><point name="center" x="0" y="-0.45" z="-0.2"/><float name="radius" value="0.5"/><bsdf type="roughconductor"><string name="material" value="Au"/><float name="alpha" value="0.15"/></bsdf></shape>
<shape type="sphere"><point name="center" x="-0.55" y="-0.7" z="0.3"/><float name="radius" value="0.25"/><bsdf type="conductor"/></shape>
<shape type="rectangle"><transform name="to_world"><scale x="0.3" y="0.3"/><translate x="0.6" y="0.3" z="-0.99"/></transform><bsdf type="roughconductor"><float name="alpha" value="0.2"/></bsdf></shape>
<sensor type="perspective"><float name="fov" value="40"/><transform name="to_world"><lookat origin="0,0,3.4" target="0,0,-0.2" up="0,1,0"/></transform><sampler type="independent"><integer name="sample_count" value="256"/></sampler><film type="hdrfilm"><integer name="width" value="128"/><integer name="height" value="128"/><rfilter type="box"/></film></sensor>
</scene>
