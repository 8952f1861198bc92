# A real trial's size for the lifted test: seven joints of the 1989 kind (Table 1 loops for
# joints 2 and 3, scaled inertias and gains for the others), sampled at 1 kHz for 10 s:
# 10,001 samples per joint. Nothing in it comes from the paper but its law.
#   ilc analyze params/deluca_paesano_ulivi_1989.yaml params/variants/deluca_1989_seven_joints_1khz.yaml
/**:
  ros__parameters:
    scenario:
      name: deluca_1989_seven_joints_1khz
      description: "Seven geared joints under PD at 1 kHz, 10 s trial, alpha = 0.25, beta = 1/(1 + 0.008 s)"
    joints: [joint1, joint2, joint3, joint4, joint5, joint6, joint7]
    sample_period: 0.001
    plant:
      inertia: [120.0, 82.5, 26.0, 12.0, 6.0, 3.0, 1.5]
      damping: [160.0, 130.0, 100.0, 60.0, 40.0, 25.0, 15.0]
      residual_gravity: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
      coulomb_friction: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
      static_friction: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    controller:
      kp_amp: [30.0, 22.7, 47.2, 40.0, 35.0, 30.0, 25.0]
      kd_amp: [25.0, 20.4, 12.3, 8.0, 5.0, 3.0, 2.0]
      torque_constant: [45.7, 45.7, 27.5, 20.0, 12.0, 8.0, 5.0]
    reference:
      start: [-80.0, -80.0, -80.0, -80.0, -80.0, -80.0, -80.0]
      travel: [160.0, 160.0, 160.0, 160.0, 160.0, 160.0, 160.0]
      max_velocity: [50.0, 50.0, 50.0, 50.0, 50.0, 50.0, 50.0]
      max_acceleration: [40.0, 50.0, 50.0, 50.0, 50.0, 50.0, 50.0]
      final_hold: 1.1                # 2 x 4.45 s strokes + 1.1 s = 10 s: 10,001 samples
