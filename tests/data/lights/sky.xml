<scene version="3.0.0">
<!-- An open scene under an environment map (sky.exr: a blue sky, a brown
     ground and a small bright sun; made by scripts/lights_reference.py):
     a floor, a diffuse sphere, a mirror sphere and a cube. -->
<integrator type="path"><integer name="max_depth" value="-1"/></integrator>
<shape type="rectangle"><transform name="to_world"><rotate x="1" angle="-90"/><scale value="2.5"/><translate y="-1"/></transform><bsdf type="diffuse"><rgb name="reflectance" value="0.6,0.6,0.55"/></bsdf></shape>
<shape type="sphere"><point name="center" x="-0.6" y="-0.5" z="0"/><float name="radius" value="0.5"/><bsdf type="diffuse"><rgb name="reflectance" value="0.8,0.4,0.3"/></bsdf></shape>
<shape type="sphere"><point name="center" x="0.65" y="-0.6" z="0.3"/><float name="radius" value="0.4"/><bsdf type="conductor"><string name="material" value="none"/><rgb name="specular_reflectance" value="0.9,0.9,0.9"/></bsdf></shape>
<shape type="cube"><transform name="to_world"><scale value="0.3"/><rotate y="1" angle="30"/><translate x="0.1" y="-0.7" z="-0.9"/></transform><bsdf type="diffuse"><rgb name="reflectance" value="0.3,0.6,0.3"/></bsdf></shape>
<emitter type="envmap"><string name="filename" value="sky.exr"/><float name="scale" value="1.5"/><transform name="to_world"><rotate y="1" angle="40"/></transform></emitter>
<sensor type="perspective"><float name="fov" value="45"/><transform name="to_world"><lookat origin="0,0.6,3.5" target="0,-0.5,0" up="0,1,0"/></transform><sampler type="independent"><integer name="sample_count" value="1024"/></sampler><film type="hdrfilm"><integer name="width" value="96"/><integer name="height" value="96"/><rfilter type="box"/></film></sensor>
</scene>
