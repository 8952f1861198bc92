# Kavli 1992's law on a 7-joint arm: the KUKA LBR iiwa of the simulator (params/sim_kuka_iiwa.yaml,
# params/controller_kuka_iiwa.yaml), its pitch joints 2, 4, 6 following Kavli's mirrored
# fifth-order polynomial (Fig. 9) scaled to 0.4 rad, the others holding, 100 Hz as in the paper.
# u_{k+1} = B u_k + L e_k (eq. 12) with B Kavli's 27-tap 5 Hz Hanning low pass (Table 2) and
# L = B P^-1, P the loop from a feedforward effort to the position of each joint's PD, modelled
# per joint as J q'' + D q' = u with J the diagonal of the mass matrix at the start pose (the PyBullet
# arm is coupled and has gravity: the learning takes the gravity torque over, the model does not
# know it). The memory is added to the effort (the controller's injection).
# The yaw axes 1, 3 and 7 hold still and are not learned (L = 0): their small errors come from the
# pitch joints' motion through the off-diagonal inertia (M13 above all), which the per-joint model
# does not have, and learning them with it makes them grow (measured: 1e-4 -> 3e-3 rad in 4 trials);
# the wrist yaw 5, which gravity loads at the start, learns with half the inverse model.
#
#   ilc analyze params/kavli_kuka_iiwa.yaml
#   ilc run     params/kavli_kuka_iiwa.yaml
/**:
  ros__parameters:
    scenario:
      name: kavli_kuka_iiwa
      robot: kuka_iiwa                 # ilc run: params/sim_kuka_iiwa.yaml + params/controller_kuka_iiwa.yaml
      description: "Kavli 1992 law on the KUKA iiwa's 7 joints: 5 Hz zero-phase B, L = B P^-1 of the PD loops"
      trials: 8
    joints: [lbr_iiwa_joint_1, lbr_iiwa_joint_2, lbr_iiwa_joint_3, lbr_iiwa_joint_4, lbr_iiwa_joint_5, lbr_iiwa_joint_6, lbr_iiwa_joint_7]
    sample_period: 0.01
    plant:
      model: geared_arm_1989           # J q'' + D q' = u per joint, closed by the PD (eq. 16)
      inertia: [1.56, 2.76, 0.414, 0.53, 0.0155, 0.0108, 0.0006]   # M_ii(q0), kg m^2
      damping: [0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5]   # N m s/rad, the URDF's
    controller:
      kp: [156.0, 1104.0, 41.0, 212.0, 6.2, 4.3, 0.24]   # N m/rad, params/controller_kuka_iiwa.yaml
      kd: [31.0, 110.0, 8.3, 21.0, 0.62, 0.43, 0.024]
      effort_limit: 300.0
    reference:
      type: kavli_1992
      delay: 0.5
      scale: [0.0, 1.0e-5, 0.0, 1.0e-5, 0.0, 1.0e-5, 0.0]
      offset: [0.0, 0.5, 0.0, -1.0, 0.0, 0.5, 0.0]
    law:
      type: kavli
      learning_filter:                 # L = B P^-1, per joint
        lbr_iiwa_joint_1:
          type: cascade
          stages: [inverse_model, lowpass]
          inverse_model:               # P^-1 = 1.56 s^2 + 31.5 s + 156, not learned: see above
            type: fir
            taps: [0, -0, 0]
            origin: 1
            end: hold                  # as Kavli's inverse AR: outputs needing unrecorded samples hold the last
          lowpass: {type: windowed_sinc, cutoff_hz: 5.0, taps: 27, window: hann, window_definition: oppenheim_schafer}
        lbr_iiwa_joint_2:
          type: cascade
          stages: [inverse_model, lowpass]
          inverse_model:               # P^-1 = 2.76 s^2 + 110.5 s + 1104, central differences
            type: fir
            taps: [33125, -54096, 22075]
            origin: 1
            end: hold                  # as Kavli's inverse AR: outputs needing unrecorded samples hold the last
          lowpass: {type: windowed_sinc, cutoff_hz: 5.0, taps: 27, window: hann, window_definition: oppenheim_schafer}
        lbr_iiwa_joint_3:
          type: cascade
          stages: [inverse_model, lowpass]
          inverse_model:               # P^-1 = 0.414 s^2 + 8.8 s + 41, not learned: see above
            type: fir
            taps: [0, -0, 0]
            origin: 1
            end: hold                  # as Kavli's inverse AR: outputs needing unrecorded samples hold the last
          lowpass: {type: windowed_sinc, cutoff_hz: 5.0, taps: 27, window: hann, window_definition: oppenheim_schafer}
        lbr_iiwa_joint_4:
          type: cascade
          stages: [inverse_model, lowpass]
          inverse_model:               # P^-1 = 0.53 s^2 + 21.5 s + 212, central differences
            type: fir
            taps: [6375, -10388, 4225]
            origin: 1
            end: hold                  # as Kavli's inverse AR: outputs needing unrecorded samples hold the last
          lowpass: {type: windowed_sinc, cutoff_hz: 5.0, taps: 27, window: hann, window_definition: oppenheim_schafer}
        lbr_iiwa_joint_5:
          type: cascade
          stages: [inverse_model, lowpass]
          inverse_model:               # P^-1 = 0.0155 s^2 + 1.12 s + 6.2, central differences, x 0.5: see above
            type: fir
            taps: [105.5, -151.9, 49.5]
            origin: 1
            end: hold                  # as Kavli's inverse AR: outputs needing unrecorded samples hold the last
          lowpass: {type: windowed_sinc, cutoff_hz: 5.0, taps: 27, window: hann, window_definition: oppenheim_schafer}
        lbr_iiwa_joint_6:
          type: cascade
          stages: [inverse_model, lowpass]
          inverse_model:               # P^-1 = 0.0108 s^2 + 0.93 s + 4.3, central differences
            type: fir
            taps: [154.5, -211.7, 61.5]
            origin: 1
            end: hold                  # as Kavli's inverse AR: outputs needing unrecorded samples hold the last
          lowpass: {type: windowed_sinc, cutoff_hz: 5.0, taps: 27, window: hann, window_definition: oppenheim_schafer}
        lbr_iiwa_joint_7:
          type: cascade
          stages: [inverse_model, lowpass]
          inverse_model:               # P^-1 = 0.0006 s^2 + 0.524 s + 0.24, not learned: see above
            type: fir
            taps: [0, -0, -0]
            origin: 1
            end: hold                  # as Kavli's inverse AR: outputs needing unrecorded samples hold the last
          lowpass: {type: windowed_sinc, cutoff_hz: 5.0, taps: 27, window: hann, window_definition: oppenheim_schafer}
      memory_filter: {type: windowed_sinc, cutoff_hz: 5.0, taps: 27, window: hann, window_definition: oppenheim_schafer}
    certificate:
      margin: 0.7071067811865476
