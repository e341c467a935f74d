<!--
  Test pad: a flat 400 x 400 m asphalt floor and one car, used by
  scripts/calibrate_car.py and tests/test_vehicle.py.
  View:  python -m mujoco.viewer --mjcf=assets/scenes/testpad.xml
  The car is attached with prefix "car/": bind it with Car(model, prefix="car/")
  (an empty prefix makes MuJoCo warn on every load), or drive it from
  data.ctrl alone (car.xml's header lists the controls). Its free joint `root`
  sits on the wrapper body `car`, whose origin is the chassis origin (the
  ground point midway between the axles). Keyframe `home` puts it at rest.
-->
<mujoco model="testpad">
  <!-- The car's options (see car.xml): <attach> does not bring them along. -->
  <option timestep="0.005" integrator="implicitfast" cone="elliptic" solver="PGS"/>

  <visual>
    <headlight ambient="0.4 0.4 0.4" diffuse="0.6 0.6 0.6"/>
    <global offwidth="640" offheight="480"/>
  </visual>

  <asset>
    <model name="car" file="../vehicles/car.xml"/>
    <texture name="grid" type="2d" builtin="checker" width="512" height="512"
             rgb1="0.25 0.25 0.27" rgb2="0.3 0.3 0.32" mark="edge" markrgb="0.8 0.8 0.8"/>
    <material name="asphalt" texture="grid" texrepeat="80 80" reflectance="0"/>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.6 0.75 0.9" rgb2="0.9 0.95 1" width="256" height="256"/>
  </asset>

  <worldbody>
    <light name="sun" directional="true" pos="0 0 50" dir="-0.3 -0.2 -1" castshadow="false"/>
    <!-- Drivable surface: contype=1 conaffinity=0 (project-wide contact bits). -->
    <geom name="floor" type="plane" size="200 200 0.1" material="asphalt"
          contype="1" conaffinity="0" condim="3" friction="1.0" user="1"/>
    <body name="car" pos="0 0 0">
      <freejoint name="root"/>
      <attach model="car" body="chassis" prefix="car/"/>
    </body>
  </worldbody>

  <!-- home: the car at rest at the origin, heading +x, its tyres 0.9 mm into the
       floor where they settle under its weight (mjdrive.vehicle.STATIC_SINK), so it
       neither drops nor bounces. The rest of qpos (suspension, steering, wheels)
       is the model's qpos0, qvel and ctrl are zero: no throttle, no brake.
       mj_resetDataKeyframe(model, data, model.key("home").id) -->
  <keyframe>
    <key name="home" qpos="0 0 -0.0009 1 0 0 0"/>
  </keyframe>
</mujoco>
