<scene version="3.0.0">
    <default name="p0" value="01234567"/>
    <default name="p1" value="$p0$p0$p0$p0$p0$p0$p0$p0"/>
    <default name="p2" value="$p1$p1$p1$p1$p1$p1$p1$p1"/>
    <default name="p3" value="$p2$p2$p2$p2$p2$p2$p2$p2"/>
    <default name="p4" value="$p3$p3$p3$p3$p3$p3$p3$p3"/>
    <default name="p5" value="$p4$p4$p4$p4$p4$p4$p4$p4"/>
    <default name="p6" value="$p5$p5$p5$p5$p5$p5$p5$p5"/>
    <default name="p7" value="$p6$p6$p6$p6$p6$p6$p6$p6"/>
    <default name="p8" value="$p7$p7$p7$p7$p7$p7$p7$p7"/>
    <default name="p9" value="$p8$p8$p8$p8$p8$p8$p8$p8"/>
    <default name="p10" value="$p9$p9$p9$p9$p9$p9$p9$p9"/>
    <default name="p11" value="$p10$p10$p10$p10$p10$p10$p10$p10"/>
    <default name="p12" value="$p11$p11$p11$p11$p11$p11$p11$p11"/>
    <shape type="sphere"><float name="radius" value="$p12"/></shape>
</scene>
