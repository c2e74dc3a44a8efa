<scene version="3.0.0">
<!-- A box open at the front with textures on every kind of surface vlf
     parametrises: made by hand, images and reference by
     scripts/texture_reference.py, compared by tests/textures.rs. -->
<integrator type="path"><integer name="max_depth" value="-1"/></integrator>
<texture type="checkerboard" id="checks">
  <rgb name="color0" value="0.75,0.75,0.75"/>
  <rgb name="color1" value="0.15,0.15,0.45"/>
  <transform name="to_uv"><scale x="4" y="4"/></transform>
</texture>
<!-- ceiling -->
<shape type="rectangle"><transform name="to_world"><matrix value="1 0 0 0 0 0 -1 1 0 1 0 0 0 0 0 1"/></transform><bsdf type="diffuse"><rgb name="reflectance" value="0.7,0.7,0.7"/></bsdf></shape>
<!-- floor: an OBJ with vt, a PNG -->
<shape type="obj"><string name="filename" value="floor.obj"/>
  <bsdf type="diffuse"><texture type="bitmap" name="reflectance"><string name="filename" value="floor.png"/></texture></bsdf>
</shape>
<!-- back wall: a checkerboard -->
<shape type="rectangle"><transform name="to_world"><matrix value="1 0 0 0 0 1 0 0 0 0 1 -1 0 0 0 1"/></transform>
  <bsdf type="diffuse"><texture type="checkerboard" name="reflectance">
    <rgb name="color0" value="0.8,0.8,0.8"/><rgb name="color1" value="0.6,0.25,0.1"/>
    <transform name="to_uv"><scale x="3" y="3"/></transform>
  </texture></bsdf>
</shape>
<!-- left wall -->
<shape type="rectangle"><transform name="to_world"><matrix value="0 0 1 -1 0 1 0 0 -1 0 0 0 0 0 0 1"/></transform><bsdf type="diffuse"><rgb name="reflectance" value="0.63,0.065,0.05"/></bsdf></shape>
<!-- right wall: diffuse blended with a mirror whose reflectance is the checkerboard -->
<shape type="rectangle"><transform name="to_world"><matrix value="0 0 -1 1 0 1 0 0 1 0 0 0 0 0 0 1"/></transform>
  <bsdf type="blendbsdf"><float name="weight" value="0.4"/>
    <bsdf type="diffuse"><rgb name="reflectance" value="0.32,0.8,0.32"/></bsdf>
    <bsdf type="conductor"><string name="material" value="none"/><ref name="specular_reflectance" id="checks"/></bsdf>
  </bsdf>
</shape>
<!-- a sphere with a bitmap read nearest, pole up -->
<shape type="sphere"><float name="radius" value="0.4"/>
  <transform name="to_world"><rotate x="1" angle="-90"/><translate x="0.4" y="-0.6" z="-0.35"/></transform>
  <bsdf type="diffuse"><texture type="bitmap" name="reflectance"><string name="filename" value="globe.png"/><string name="filter_type" value="nearest"/></texture></bsdf>
</shape>
<!-- a cube with the checkerboard by reference, two-sided -->
<shape type="cube">
  <transform name="to_world"><scale value="0.22"/><rotate y="1" angle="30"/><translate x="-0.45" y="-0.78" z="-0.1"/></transform>
  <bsdf type="twosided"><bsdf type="diffuse"><ref name="reflectance" id="checks"/></bsdf></bsdf>
</shape>
<!-- the light -->
<shape type="sphere"><point name="center" x="0" y="0.6" z="-0.3"/><float name="radius" value="0.12"/><bsdf type="diffuse"><rgb name="reflectance" value="0,0,0"/></bsdf><emitter type="area"><rgb name="radiance" value="9,8.3,7.2"/></emitter></shape>
<sensor type="perspective"><float name="fov" value="40"/><transform name="to_world"><lookat origin="0,0.7,3.3" target="0,-0.35,-0.2" up="0,1,0"/></transform><sampler type="independent"><integer name="sample_count" value="1024"/></sampler><film type="hdrfilm"><integer name="width" value="96"/><integer name="height" value="96"/><rfilter type="box"/></film></sensor>
</scene>
