<scene version="3.0.0">
    <default name="reflect" value="0.25"/>
    <include filename="include_part.xml"/>
    <shape type="sphere">
        <float name="radius" value="0.5"/>
        <ref id="shared_grey"/>
    </shape>
</scene>
