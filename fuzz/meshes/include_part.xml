<scene version="3.0.0">
    <!-- included: defines a BSDF used by the including file, and one shape -->
    <bsdf type="diffuse" id="shared_grey">
        <rgb name="reflectance" value="$reflect"/>
    </bsdf>
    <shape type="obj" id="quad">
        <string name="filename" value="quad.obj"/>
        <ref id="shared_grey"/>
    </shape>
</scene>
