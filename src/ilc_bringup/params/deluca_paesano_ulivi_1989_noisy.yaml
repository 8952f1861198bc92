# De Luca, Paesano, Ulivi 1989 on a noisy arm: deluca_paesano_ulivi_1989.yaml (joints 2 and 3
# of the geared prototype arm, PD (eq. 14) + learned torque, v_{k+1} = alpha u'_k + beta v_k,
# alpha = 0.25, beta = 1/(1 + 0.008 s)) with the non-repeating parts of a real arm (noise.*):
# sensor noise and the paper's 16-bit resolver / 11-bit tachometer quantisation, a band-limited
# disturbance torque that differs in every trial, a random start-pose error. Trial k draws them
# from numpy.random.default_rng([noise.seed, k]); `ilc run` forwards the same keys to the
# simulator. How the sizes were chosen: see the noise section below.
#
#   ilc simulate params/deluca_paesano_ulivi_1989_noisy.yaml --trials 40
#
# ROS 2 parameter file form: every node reads the keys it declares from /**.
/**:
  ros__parameters:
    scenario:
      name: deluca_paesano_ulivi_1989_noisy
      robot: deluca_1989             # ilc run: params/sim_deluca_1989.yaml + params/controller_deluca_1989.yaml
      description: "De Luca, Paesano, Ulivi 1989 on a noisy arm - sensor noise, 16/11-bit quantisation, trial-varying friction torque, start-pose error"
      trials: 40                     # long enough to sit at the floor for many trials
    joints: [joint2, joint3]
    sample_period: 0.0004            # 400 us DSP loop
    plant:
      model: geared_arm_1989         # J q'' + D q' = u per joint, eq. (16)
      inertia: [82.5, 26.0]          # J_i, kg m^2 (Table 1)
      damping: [130.0, 100.0]        # D_i, N m / (rad/s) (Table 1)
      residual_gravity: [0.0, 0.0]   # ~90 % of gravity is balanced by springs; the rest is not given
      coulomb_friction: [0.0, 0.0]   # the paper names high static friction but gives no value
      static_friction: [0.0, 0.0]
      quantisation:                  # off here: noise.position_resolution / velocity_resolution
        position: 0.0                # carry it (giving both is refused)
        velocity: 0.0
    noise:
      # The parts of a trial that do not repeat, sized for this arm:
      # - quantisation: the paper's converters, the 16-bit resolver (2 pi / 2^16 = 9.59e-5 rad per
      #   count) and the 11-bit tachometer (1 / 2^11 = 4.88e-4 rad/s per count over +-1 rad/s);
      # - white sensor noise of about one count on each (converter and cable noise of a few LSB is
      #   what such converters show; more would be a faulty sensor);
      # - a disturbance torque band-limited to 0.1-1 Hz: the friction the paper names (high static
      #   friction, the 0.5 deg residual of the real arm) changing from trial to trial (temperature,
      #   lubricant, where the gear teeth mesh). At 50 deg/s, 0.1-1 Hz is friction that varies over
      #   50-500 deg of joint travel. Its std, 12 and 6 N m, is 7 % and 5.5 % of the motion's peak
      #   torque J q'' + D q' (171 and 110 N m; 12 % and 8.5 % of its RMS, 99 and 71 N m): a friction
      #   level varying by that much between trials is ordinary on a geared joint with high
      #   friction. It makes the non-repeating part of one trial's error (RMS of (e_k - e_{k-1}) /
      #   sqrt 2 at a fixed memory) about 2.5 times the noise-free converged residual (0.0018 and
      #   0.0015 rad after 40 trials), so that the floor is visibly set by the noise, and it stays
      #   below the real arm's 0.5 deg (8.7e-3 rad);
      # - a start-pose error of 0.01 deg (1.75e-4 rad), about two resolver counts: the PD brings
      #   the arm back to rest on its measured position, itself a count or two off, and static
      #   friction holds it where it stops.
      seed: 1
      position_std: [9.587e-05]              # rad, one resolver count (2 pi / 2^16)
      velocity_std: [4.883e-04]              # rad/s, one tachometer count (1 / 2^11)
      position_resolution: 9.587379924285257e-05   # rad, 2 pi / 2^16
      velocity_resolution: 4.8828125e-04     # rad/s, 1 / 2^11
      disturbance_std: [12.0, 6.0]           # N m, per joint
      disturbance_band_hz: [0.1, 1.0]        # Hz
      start_std: [1.745e-04]                 # rad, 0.01 deg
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
    floor:                           # once a trial is at the noise floor (docs/noisy_arm.md)
      strategy: fixed_gain           # fixed_gain (the law as configured) | decreasing_gain | average | stop_at_floor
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
