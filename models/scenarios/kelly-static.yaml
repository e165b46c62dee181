# The loop of kelly-circle with a fixed target and no friction: the setting of the
# papers' stability argument (Kelly eq. 13), linearised and sampled by `vservo analyze`.
kind: kelly
description: Kelly et al.'s loop with a fixed target and no friction, for the stability analysis (eq. 13)
robot:
  model: cicese
  preset: reyes-kelly
  q0_deg: [10.0, 70.0]
  viscous_friction: false
  coulomb_friction: false
  torque_limits: true
camera:
  preset: kelly-circle
# Same gains as kelly-circle (see that file for why).
inner_loop:
  Kp: [1600.0, 1600.0]
  Kv: [100.0, 100.0]
controller:
  law: tanh
  K: [120.0, 120.0]
  Gamma: [0.04, 0.04]
  outer_loop: held-feature
target:
  kind: static
  center_px: [220.0, 220.0]
timing:
  T_c: 0.0025
  T_v: 0.05
  latency_steps: 0
simulation:
  duration: 5.0
  camera: analytic
  sampling: multirate
