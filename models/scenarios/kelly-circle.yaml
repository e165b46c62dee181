# Kelly, Reyes, Moreno & Hutchinson, section 5: the planar arm's tip follows a
# circle in the image, u_d = 220 + 55 sin t, v_d = 220 + 55 cos t px, from
# q(0) = (10, 70) deg at rest; control at 2.5 ms, vision at 50 ms; friction on.
kind: kelly
description: Kelly et al. section 5 - the tip follows a circle in the image (two loops, 2.5 ms / 50 ms, friction on)
robot:
  model: cicese
  preset: reyes-kelly
  q0_deg: [10.0, 70.0]
  viscous_friction: true
  coulomb_friction: true
  coulomb_velocity: 0.05
  torque_limits: true
camera:
  preset: kelly-circle
# The paper gives no gains; these are chosen.
# Inner loop (eq. 8-9): s^2 + Kv s + Kp has roots -20 and -80 1/s, fast against the
# outer loop and slow against T_c (80 * 2.5 ms = 0.2). Its stiffness M Kp also sets how
# far Coulomb friction (7.2 N m on joint 1) pulls the arm off when a joint reverses:
# with Kp = 400 that was 13 px, with 1600 it is about 3 px.
inner_loop:
  Kp: [1600.0, 1600.0]
  Kv: [100.0, 100.0]
# Outer loop (eq. 14-15): K tanh(Gamma e) caps the commanded image speed at
# K = 120 px/s (the initial error is 42 and 194 px; the circle moves at 55 px/s),
# and its slope K Gamma = 4.8 1/s near zero error, 10x below the 2 / T_v = 40 1/s at
# which a loop sampled every 50 ms would lose stability. Peak torques of the run stay
# well inside 150 and 15 N m.
controller:
  law: tanh
  K: [120.0, 120.0]
  Gamma: [0.04, 0.04]
  outer_loop: held-feature
target:
  kind: circle
  center_px: [220.0, 220.0]
  radius_px: 55.0
  omega: 1.0
timing:
  T_c: 0.0025
  T_v: 0.05
  latency_steps: 0
simulation:
  duration: 10.0
  camera: rendered
  sampling: multirate
