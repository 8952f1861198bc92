# De Luca, Paesano, Ulivi 1989: "A frequency-domain approach to learning control:
# implementation for a robot manipulator". Joints 2 and 3 of the geared prototype arm,
# PD loop (eq. 14) with the learned torque v_k added to its effort (eq. 2), updated by
# v_{k+1} = alpha u'_k + beta v_k (eq. 4) with alpha = 0.25, beta = 1/(1 + 0.008 s).
#
#   ilc analyze  params/deluca_paesano_ulivi_1989.yaml
#   ilc simulate params/deluca_paesano_ulivi_1989.yaml --plot out/deluca_1989.png
#   variant beta = 1:  ilc simulate params/deluca_paesano_ulivi_1989.yaml params/variants/deluca_1989_beta_one.yaml
#
# ROS 2 parameter file form: every node reads the keys it declares from /**.
/**:
  ros__parameters:
    scenario:
      name: deluca_paesano_ulivi_1989
      robot: deluca_1989             # ilc run: params/sim_deluca_1989.yaml + params/controller_deluca_1989.yaml
      description: "De Luca, Paesano, Ulivi 1989 - geared arm, joints 2-3, PD + torque memory, alpha = 0.25, beta = 1/(1 + 0.008 s)"
      trials: 12                     # Figs. 6-8 show trials 1 to 12
    joints: [joint2, joint3]
    sample_period: 0.0004            # 400 us DSP loop
    plant:
      model: geared_arm_1989         # J q'' + D q' = u per joint, eq. (16)
      inertia: [82.5, 26.0]          # J_i, kg m^2 (Table 1)
      damping: [130.0, 100.0]        # D_i, N m / (rad/s) (Table 1)
      residual_gravity: [0.0, 0.0]   # ~90 % of gravity is balanced by springs; the rest is not given
      coulomb_friction: [0.0, 0.0]   # the paper names high static friction but gives no value
      static_friction: [0.0, 0.0]
      quantisation:
        position: 0.0                # 2 pi / 2^16 for the 16-bit resolver; 0 = off
        velocity: 0.0                # 1 / 2^11 rad/s for the 11-bit tachometer; 0 = off
    controller:
      kp_amp: [22.7, 47.2]           # K_P, A/rad (Table 1)
      kd_amp: [20.4, 12.3]           # K_D, A/(rad/s) (Table 1)
      torque_constant: [45.7, 27.5]  # K_M, N m/A (Table 1): torque gains are K_P K_M, K_D K_M
      feedback_timing: sampled       # PD computed at each 400 us sample and held (the DSP)
    reference:
      type: back_and_forth_trapezoid # Fig. 5: 160 deg back and forth around the upward arm
      unit: deg
      start: [-80.0, -80.0]
      travel: [160.0, 160.0]
      max_velocity: [50.0, 50.0]
      max_acceleration: [40.0, 50.0]
      final_hold: 0.1                # 2 x 4.45 s strokes + 0.1 s = 9 s ("about 9 s")
    law:
      type: de_luca_paesano_ulivi
      alpha:
        type: gain
        value: 0.25
      beta:
        type: transfer_function      # 1 / (1 + 0.008 s): 19.9 Hz cut-off
        num: [1.0]
        den: [0.008, 1.0]
        application: causal          # one causal pass, discretised (bilinear) at 400 us
    excitation:                      # identification trials (ilc identify); the controller reads the same keys
      kind: none                     # none | multisine: a seeded random-phase multisine added to the memory
      trials: [2]                    # the trials that carry it when kind is multisine ([] = every trial)
      amplitude: [9.14, 5.5]         # N m peak: 2 % of the controller's 10 A limit (457, 275 N m; the default
                                     # where controller.effort_limit is given)
      band_hz: [0.5, 20.0]           # lines every 1 / period Hz in this band
      period: 2.0                    # s; ilc identify --segment 2 then sees whole periods
      seed: 1
    certificate:
      margin: 0.7071067811865476     # Kavli's 1/sqrt(2)
      unmodelled_delay: 0.0          # s; > 0 adds the nominal loop with this delay to the model set
      max_lifted_samples: 100000     # matrix-free lifted test up to this trial length (22,501 here: ~1 s); 0 = off
      # unmodelled_modes: frequency_hz [Hz] and damping [zeta], two lists of equal length: each pair adds the
      # loop with a transmission mode w^2/(s^2 + 2 zeta w s + w^2) inside the PD (variants/deluca_1989_modes.yaml)
