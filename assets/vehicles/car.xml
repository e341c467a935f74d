<!--
  mjdrive sedan: 1500 kg, 4.5 x 1.8 x 1.45 m, wheelbase 2.70 m, track 1.55 m,
  rear-wheel drive through an open differential, Ackermann steering split in
  Python (mjdrive/vehicle.py), sliding-pillar suspension with anti-roll bars.

  Why a suspension: MuJoCo's soft contact pushes a sliding contact apart (the
  normal push grows with friction x sliding speed), so a rigid car whose tyres
  slide (full lock at 100 km/h, braking in a turn) was thrown metres into the
  air and rolled over. With sprung 30 kg wheels the push only lifts a wheel
  for a moment: over the same manoeuvres the body rises at most a few cm
  (scripts/calibrate_car.py, "Hard manoeuvres").

  Frames: x forward, y left, z up; positive yaw turns left.
  Origin: the root body `chassis` has its origin on the ground, midway between
  the axles. The file has NO free joint (PyMJCF refuses a nested one): whoever
  places the car adds it, on `chassis` or on a wrapper body around it.
  Angles: no attribute here is an angle in the compiler's unit (orientations
  are zaxis/quat, knuckle travel is limited by the actuators' ctrlrange, which
  is always radians), so the car means the same under angle="degree" parents.

  Contact bits (project-wide): ground/curbs contype=1 conaffinity=0; tyre
  spheres contype=0 conaffinity=1 (touch only ground and curbs); body boxes
  contype=2 conaffinity=3 (hit buildings, poles, cars, and the ground on a
  roll-over); visual-only geoms contype=0 conaffinity=0.
  Geom groups: 0 body boxes (collide and are seen), 2 visual-only,
  3 tyre spheres (collision only, hidden by default); sites are group 4.
  Every geom has user="7" (SemanticClass.VEHICLE).
-->
<mujoco model="car">
  <!-- implicitfast: the drive's speed terms and the dampers are integrated
       implicitly (Euler gave the same table, 15 % faster, with less margin).
       Elliptic cones: pyramidal ones make grip depend on the heading (100-0
       km/h in 43.6 m at yaw 0, 64.6 m at 45 deg). PGS: the same results as
       Newton at about twice the steps/s. MjSpec.attach drops <option>: scene
       builders call mjdrive.vehicle.set_physics_options. -->
  <option timestep="0.005" integrator="implicitfast" cone="elliptic" solver="PGS"/>

  <default>
    <default class="car">
      <geom user="7"/>
      <site group="4" rgba="1 0.6 0 0.3"/>
      <default class="body">
        <geom type="box" contype="2" conaffinity="3" condim="3" friction="0.5" material="paint" group="0"/>
      </default>
      <default class="visual">
        <geom type="box" contype="0" conaffinity="0" group="2" mass="0"/>
      </default>
      <default class="tyre">
        <!-- condim 3: the hinge already fixes the spin axis, so sliding
             friction is all a point contact needs; rolling resistance is the
             joint damping and the drive's drag term, not contact rows. -->
        <geom type="sphere" size="0.33" contype="0" conaffinity="1" condim="3"
              friction="1.0" group="3" rgba="0.1 0.1 0.1 1"/>
      </default>
      <default class="wheel_visual">
        <geom type="cylinder" size="0.33 0.1125" zaxis="0 1 0" contype="0" conaffinity="0"
              group="2" mass="0" material="tyre"/>
      </default>
      <default class="spin">
        <!-- damping: rolling resistance, about 0.012 of the weight at 70 km/h.
             frictionloss: the brake, written at run time by Car.apply. Its
             constraint is made nearly hard (impedance 0.9999): with the
             default 0.9 a braked car creeps 284 mm in 5 s against 30 %
             throttle, with this 0.7 mm. -->
        <joint type="hinge" axis="0 1 0" damping="0.25" frictionloss="0"
               solreffriction="0.01 1" solimpfriction="0.9999 0.9999 0.001"/>
      </default>
      <default class="suspension">
        <!-- 35 kN/m, 2.5 kN s/m per corner: 1.6 Hz body bounce, damping
             ratio 0.36; +-0.1 m travel with bump stops. springref (per wheel)
             preloads each spring so it sits at 0 under the static load. -->
        <joint type="slide" axis="0 0 1" stiffness="35000" damping="2500" range="-0.1 0.1"/>
      </default>
      <default class="steer">
        <joint type="hinge" axis="0 0 1" damping="5"/>
        <!-- timeconst 0.1 s: the wheels reach 63 % of a steering command in
             0.1 s, 95 % in 0.3 s, rather than jumping in one step. kp: stiff
             enough that the tyres' aligning moment (see the trail below)
             barely unwinds the steering: turning circles within 0.5 % of
             Ackermann (1.5 % with kp 4000). -->
        <position kp="12000" dampratio="1" timeconst="0.1" ctrlrange="-0.65 0.65"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="paint" rgba="0.75 0.08 0.08 1" specular="0.6" shininess="0.6" reflectance="0.1"/>
    <material name="glass" rgba="0.08 0.1 0.14 1" specular="0.9" shininess="0.9"/>
    <material name="trim" rgba="0.06 0.06 0.06 1"/>
    <material name="tyre" rgba="0.05 0.05 0.05 1" specular="0.1"/>
    <material name="rim" rgba="0.7 0.7 0.72 1" specular="0.8" shininess="0.8"/>
    <material name="headlight" rgba="1 0.97 0.85 1" emission="0.5"/>
    <material name="taillight" rgba="0.8 0.02 0.02 1" emission="0.3"/>
  </asset>

  <worldbody>
    <body name="chassis" childclass="car">
      <!-- 1380 kg sprung + 4 x 30 kg unsprung; 52 % on the front axle,
           centre of mass 0.5 m up. -->
      <inertial pos="0.05 0 0.52" mass="1380" diaginertia="550 2300 2500"/>

      <!-- Collision shape, also what is seen: upper body, narrow floor pan
           between the wheels (so the wheels show below the sills), cabin. -->
      <geom name="body" class="body" pos="0.05 0 0.65" size="2.25 0.9 0.2"/>
      <geom name="underbody" class="body" pos="0.05 0 0.315" size="2.2 0.62 0.135"/>
      <geom name="cabin" class="body" pos="-0.35 0 1.15" size="1.0 0.76 0.3"/>

      <geom name="windscreen" class="visual" material="glass" pos="0.875 0 1.15"
            size="0.02 0.72 0.375" zaxis="-0.6 0 0.8"/>
      <geom name="rear_window" class="visual" material="glass" pos="-1.55 0 1.15"
            size="0.02 0.72 0.36" zaxis="0.555 0 0.832"/>
      <geom name="side_windows_left" class="visual" material="glass" pos="-0.35 0.765 1.17"
            size="0.85 0.01 0.2"/>
      <geom name="side_windows_right" class="visual" material="glass" pos="-0.35 -0.765 1.17"
            size="0.85 0.01 0.2"/>
      <geom name="bumper_front" class="visual" material="trim" pos="2.29 0 0.4" size="0.03 0.88 0.1"/>
      <geom name="bumper_rear" class="visual" material="trim" pos="-2.19 0 0.4" size="0.03 0.88 0.1"/>
      <geom name="headlight_left" class="visual" material="headlight" pos="2.29 0.62 0.7" size="0.02 0.18 0.06"/>
      <geom name="headlight_right" class="visual" material="headlight" pos="2.29 -0.62 0.7" size="0.02 0.18 0.06"/>
      <geom name="taillight_left" class="visual" material="taillight" pos="-2.19 0.65 0.72" size="0.02 0.16 0.06"/>
      <geom name="taillight_right" class="visual" material="taillight" pos="-2.19 -0.65 0.72" size="0.02 0.16 0.06"/>

      <site name="camera_mount" pos="0.8 0 1.38" size="0.03"/>
      <site name="chase_target" pos="0 0 1.0" size="0.03"/>
      <!-- 4 cm larger than the body boxes, so contact points on them lie inside. -->
      <site name="collision_zone" type="box" pos="0.05 0 0.82" size="2.29 0.94 0.67"/>

      <!-- Front knuckles: the steering axis is 3 cm ahead of the wheel centre
           (mechanical trail), so tyre side forces centre the steering. With
           the axis through the centre, nose-dive under braking tilted it to
           negative trail and the front wheels toed out until they slid. -->
      <body name="front_left_knuckle" pos="1.38 0.775 0.33">
        <inertial pos="0 0 0" mass="10" diaginertia="0.05 0.05 0.05"/>
        <joint name="front_left_suspension" class="suspension" springref="-0.1003"/>
        <joint name="front_left_steer" class="steer"/>
        <body name="front_left_wheel" pos="-0.03 0 0">
          <inertial pos="0 0 0" mass="20" diaginertia="0.6 1.0 0.6"/>
          <joint name="front_left_spin" class="spin"/>
          <geom name="front_left_tyre" class="tyre"/>
          <geom name="front_left_wheel_visual" class="wheel_visual"/>
          <geom name="front_left_rim" class="wheel_visual" material="rim" pos="0 0.06 0" size="0.2 0.06"/>
        </body>
      </body>
      <body name="front_right_knuckle" pos="1.38 -0.775 0.33">
        <inertial pos="0 0 0" mass="10" diaginertia="0.05 0.05 0.05"/>
        <joint name="front_right_suspension" class="suspension" springref="-0.1003"/>
        <joint name="front_right_steer" class="steer"/>
        <body name="front_right_wheel" pos="-0.03 0 0">
          <inertial pos="0 0 0" mass="20" diaginertia="0.6 1.0 0.6"/>
          <joint name="front_right_spin" class="spin"/>
          <geom name="front_right_tyre" class="tyre"/>
          <geom name="front_right_wheel_visual" class="wheel_visual"/>
          <geom name="front_right_rim" class="wheel_visual" material="rim" pos="0 -0.06 0" size="0.2 0.06"/>
        </body>
      </body>
      <body name="rear_left_wheel" pos="-1.35 0.775 0.33">
        <inertial pos="0 0 0" mass="30" diaginertia="0.6 1.0 0.6"/>
        <joint name="rear_left_suspension" class="suspension" springref="-0.0931"/>
        <joint name="rear_left_spin" class="spin"/>
        <geom name="rear_left_tyre" class="tyre"/>
        <geom name="rear_left_wheel_visual" class="wheel_visual"/>
        <geom name="rear_left_rim" class="wheel_visual" material="rim" pos="0 0.06 0" size="0.2 0.06"/>
      </body>
      <body name="rear_right_wheel" pos="-1.35 -0.775 0.33">
        <inertial pos="0 0 0" mass="30" diaginertia="0.6 1.0 0.6"/>
        <joint name="rear_right_suspension" class="suspension" springref="-0.0931"/>
        <joint name="rear_right_spin" class="spin"/>
        <geom name="rear_right_tyre" class="tyre"/>
        <geom name="rear_right_wheel_visual" class="wheel_visual"/>
        <geom name="rear_right_rim" class="wheel_visual" material="rim" pos="0 -0.06 0" size="0.2 0.06"/>
      </body>
    </body>
  </worldbody>

  <tendon>
    <!-- Open differential: coef 0.5 makes the tendon velocity the mean rear
         wheel speed (rad/s) and the drive force the total axle torque (N m),
         split equally between the wheels whatever their speeds. -->
    <fixed name="differential">
      <joint joint="rear_left_spin" coef="0.5"/>
      <joint joint="rear_right_spin" coef="0.5"/>
    </fixed>
    <!-- Anti-roll bars: a spring on the left-right travel difference, adding
         48 kN m/rad of roll stiffness per axle: body roll 2.5 deg/g, 5.2
         without them (measured in a steady 0.67 g turn). -->
    <fixed name="front_antiroll" stiffness="20000">
      <joint joint="front_left_suspension" coef="1"/>
      <joint joint="front_right_suspension" coef="-1"/>
    </fixed>
    <fixed name="rear_antiroll" stiffness="20000">
      <joint joint="rear_left_suspension" coef="1"/>
      <joint joint="rear_right_suspension" coef="-1"/>
    </fixed>
  </tendon>

  <actuator>
    <position name="steer_left" class="steer" joint="front_left_steer"/>
    <position name="steer_right" class="steer" joint="front_right_steer"/>
    <!-- Drive, ctrl = throttle in [0, 1], axle torque (N m) at mean rear wheel
         speed w (rad/s):  throttle * (2200 - 11.1 w) - 2.0 w.
         The gain falls linearly with speed (engine + gearbox envelope), the
         bias is a throttle-independent drag (engine braking, aerodynamics),
         so lighter throttle settles at a lower speed. Both terms are linear in
         velocity, so implicitfast integrates them implicitly. -->
    <general name="drive" tendon="differential" ctrllimited="true" ctrlrange="0 1"
             gaintype="affine" gainprm="2200 0 -11.1" biastype="affine" biasprm="0 0 -2.0"
             forcelimited="true" forcerange="-2200 2200"/>
  </actuator>

  <sensor>
    <touch name="collision_touch" site="collision_zone"/>
  </sensor>
</mujoco>
