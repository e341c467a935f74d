<!--
  mjdrive traffic cone: 0.70 m tall, a 0.38 m square base, about 4 kg.

  Frames: z up; the origin is on the ground at the cone's centre.
  The file has no joint: a scene that places cones decides how they move
  (mjdrive attaches each to a mocap body, so a reset can move it).
  Contact bits (project-wide): contype=4 conaffinity=0, like the other
  kinematic road users: the ego's body feels it, and it touches nothing else.
  Geom group 0 (seen by cameras, hit by the rangefinder beams).
  Every geom has user="12" (SemanticClass.PROP).
  View it alone: python -m mujoco.viewer --mjcf=assets/props/cone.xml
-->
<mujoco model="cone">
  <asset>
    <!-- An octagonal frustum from r = 0.16 m at z = 0.03 m to r = 0.03 m at z = 0.70 m;
         MuJoCo collides it as this convex hull. -->
    <mesh name="cone_body" vertex="0.16 0 0.03 0.1131 0.1131 0.03 0 0.16 0.03 -0.1131 0.1131 0.03
                                   -0.16 0 0.03 -0.1131 -0.1131 0.03 0 -0.16 0.03 0.1131 -0.1131 0.03
                                   0.03 0 0.7 0.0212 0.0212 0.7 0 0.03 0.7 -0.0212 0.0212 0.7
                                   -0.03 0 0.7 -0.0212 -0.0212 0.7 0 -0.03 0.7 0.0212 -0.0212 0.7"/>
    <material name="cone_orange" rgba="1.0 0.42 0.05 1"/>
    <material name="cone_base" rgba="0.08 0.08 0.08 1"/>
  </asset>
  <default>
    <default class="cone">
      <geom user="12" contype="4" conaffinity="0" group="0"/>
    </default>
  </default>
  <worldbody>
    <body name="cone" childclass="cone">
      <geom name="base" type="box" size="0.19 0.19 0.015" pos="0 0 0.015" material="cone_base" mass="2"/>
      <geom name="body" type="mesh" mesh="cone_body" material="cone_orange" mass="2"/>
    </body>
  </worldbody>
</mujoco>
