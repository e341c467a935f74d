<!--
  mjdrive sedan: 1500 kg, 4.5 x 1.8 x 1.45 m, wheelbase 2.70 m, track 1.55 m,
  rear-wheel drive through an open differential, Ackermann steering through a
  virtual steering rack and two polynomial joint equalities, a brake on each
  wheel, sliding-pillar suspension with anti-roll bars.

  Controls (data.ctrl, in this order; plain MuJoCo needs nothing else):
    steer               bicycle-model steering angle (rad), + = LEFT as MuJoCo's
                        frames have it, in [-0.5579, 0.5579] (32.0 deg). The
                        knuckles follow the rack at Ackermann angles.
    throttle            accelerator in [0, 1]: axle torque (N m) of the rear
                        axle, throttle * (2200 - 11.1 w) - 2.0 w, w the mean rear
                        wheel speed (rad/s).
    brake_front_left    brake in [0, 1] on each wheel (damper actuators): ctrl 1
    brake_front_right   brakes with up to the wheel's forcerange, 1650 N m front,
    brake_rear_left     594 N m rear, and holds the car on a slope. See the
    brake_rear_right    brake comment in <actuator> for partial braking.
  A `home` keyframe (car at rest on its tyres, ctrl zero) is in each scene file
  under assets/scenes/: mj_resetDataKeyframe(model, data, model.key("home").id).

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
  are zaxis/quat, steering travel is limited by the steer actuator's
  ctrlrange, which is always radians), so the car means the same under
  angle="degree" parents.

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
             frictionloss: mjdrive.vehicle.Car's brake, written at run time (a
             plain MuJoCo user brakes with the brake_* actuators instead). Its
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
      </default>
      <default class="brake">
        <!-- ctrl in [0, 1] scales the damping: torque = -kv * ctrl * w (N m,
             w the wheel's spin rate in rad/s), clamped to forcerange. With
             kv 1e6 N m s/rad, ctrl 1 gives the clamp above 1.6 mrad/s (0.5
             mm/s of tyre): Coulomb friction of forcerange, and below it a
             hold (on a 10 deg slope the wheels turn 2e-5 rad/s). Much more
             kv makes a held wheel chatter (3e7: the clamped force flips
             sign every step). -->
        <damper kv="1000000" ctrlrange="0 1"/>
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
      <!-- Steering rack: a virtual hinge, no geometry, whose angle is the
           bicycle-model steering angle (rad, + = left). The joint
           equalities below turn each knuckle to its Ackermann angle. The
           armature (4 kg m^2, like a steering column's reflected inertia)
           lets the stiff rack servo run stably at this timestep. -->
      <body name="steering_rack" pos="1.38 0 0.33">
        <inertial pos="0 0 0" mass="0.001" diaginertia="1e-5 1e-5 1e-5"/>
        <joint name="steering" type="hinge" axis="0 0 1" armature="4"/>
      </body>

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

  <equality>
    <!-- Ackermann geometry: each knuckle angle is a quartic of the rack
         angle d (rad), fitted to the exact Ackermann angles
         atan(L tan d / (L -+ T/2 tan d)), L = 2.70 m, T = 1.55 m, over
         |d| <= 0.57 rad: the turning centre each front wheel points at lies
         within 0.1 % of the bicycle model's radius L / tan d. The right
         wheel's polynomial is the left one's mirror, -left(-d).
         The equalities are also the steering's compliance: solref 0.02 with
         a constant impedance 0.91 makes each about as stiff as the
         12000 N m/rad servo each knuckle had, so the tyres' aligning moment
         (see the trail above) unwinds each wheel by itself, as before: at
         90 km/h the car yaws within 0.2 % of the per-knuckle servos; with
         stiff equalities it yawed 4 % more. -->
    <joint name="ackermann_left" joint1="front_left_steer" joint2="steering"
           polycoef="0 1.0009659 0.28681477 0.05902102 -0.07812027" solref="0.02 1" solimp="0.91 0.91 0.001"/>
    <joint name="ackermann_right" joint1="front_right_steer" joint2="steering"
           polycoef="0 1.0009659 -0.28681477 0.05902102 0.07812027" solref="0.02 1" solimp="0.91 0.91 0.001"/>
  </equality>

  <actuator>
    <!-- Steering, ctrl = bicycle angle (rad, + = left): a stiff position
         servo on the rack (kp in N m/rad, kv in N m s/rad); the give is in
         the equalities above. Turning circles at 3 m/s are 0.25 to 0.55 %
         larger than the bicycle model's. timeconst 0.1 s: the wheels reach
         63 % of a command in 0.13 s, 95 % in 0.33 s, rather than jumping in
         one step. ctrlrange: the inner knuckle then turns 0.65 rad
         (37.3 deg). -->
    <position name="steer" joint="steering" kp="100000" kv="1300" timeconst="0.1"
              ctrlrange="-0.5579055 0.5579055"/>
    <!-- Drive, ctrl = throttle in [0, 1], axle torque (N m) at mean rear wheel
         speed w (rad/s):  throttle * (2200 - 11.1 w) - 2.0 w.
         The gain falls linearly with speed (engine + gearbox envelope), the
         bias is a throttle-independent drag (engine braking, aerodynamics),
         so lighter throttle settles at a lower speed. Both terms are linear in
         velocity, so implicitfast integrates them implicitly. -->
    <general name="throttle" tendon="differential" ctrllimited="true" ctrlrange="0 1"
             gaintype="affine" gainprm="2200 0 -11.1" biastype="affine" biasprm="0 0 -2.0"
             forcelimited="true" forcerange="-2200 2200"/>
    <!-- Brakes, ctrl in [0, 1] per wheel; forcerange (N m) is the brake torque
         at full brake: 1650 front, 594 rear (0.36 of the front), each near its
         axle's lock limit when braking at 0.95 g on a friction-1.0 road.
         ctrl 1 on all four stops the car from 100 km/h in about 42 m (44 m with
         mjdrive's anti-lock cap) and holds
         it on a 10 deg slope. A MuJoCo damper scales its damping, not its
         torque, with ctrl, so at road speeds ctrl above about 0.001 already
         gives the full torque: for a torque proportional to a pedal p, set
         ctrl 1 and model.actuator_forcerange of the wheel to +-p * torque.
         A wheel that reaches zero speed under the clamped torque can chatter
         between the clamps for a moment (the clamped force is explicit).
         mjdrive.vehicle.Car brakes with the spin joints' frictionloss
         instead and leaves these at 0. -->
    <damper name="brake_front_left" class="brake" joint="front_left_spin" forcerange="-1650 1650"/>
    <damper name="brake_front_right" class="brake" joint="front_right_spin" forcerange="-1650 1650"/>
    <damper name="brake_rear_left" class="brake" joint="rear_left_spin" forcerange="-594 594"/>
    <damper name="brake_rear_right" class="brake" joint="rear_right_spin" forcerange="-594 594"/>
  </actuator>

  <sensor>
    <touch name="collision_touch" site="collision_zone"/>
  </sensor>
</mujoco>
