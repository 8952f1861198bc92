# ilc_controller for the simulator's kuka_iiwa robot (params/sim_kuka_iiwa.yaml): seven
# joints at 10 ms (Kavli's 100 Hz), following Kavli's fifth-order polynomial mirrored
# after a 0.5 s delay (Fig. 9), scaled from resolver units (40,000 units of travel) to
# 0.4 rad on the pitch joints about the simulator's initial configuration (the others hold); PD without gravity compensation,
# feedforward added to the effort.
/**/ilc_controller:
  ros__parameters:
    joints: [lbr_iiwa_joint_1, lbr_iiwa_joint_2, lbr_iiwa_joint_3, lbr_iiwa_joint_4, lbr_iiwa_joint_5, lbr_iiwa_joint_6, lbr_iiwa_joint_7]
    sample_period: 0.01
    controller:
      type: joint_pd
      # Critically damped on the diagonal of the mass matrix at the initial configuration,
      # M_ii(q0) = 1.56, 2.76, 0.414, 0.530, 0.0155, 0.0108, 0.0006 kg m^2: kp = M w^2, kd = 2 M w
      # with w = 20 rad/s, and w = 10 rad/s for the coupled vertical axes 1 and 3 (at 20 rad/s
      # their cross-coupling through M13 makes the 10 ms loop unstable).
      kp: [156.0, 1104.0, 41.0, 212.0, 6.2, 4.3, 0.24]
      kd: [31.0, 110.0, 8.3, 21.0, 0.62, 0.43, 0.024]
      effort_limit: 300.0
      injection: effort
    reference:
      type: kavli_1992               # 3 s, 301 samples
      delay: 0.5
      scale: [0.0, 1.0e-5, 0.0, 1.0e-5, 0.0, 1.0e-5, 0.0]   # rad per resolver unit: a 0.4 rad stroke on the pitch joints 2, 4, 6; the others hold
      offset: [0.0, 0.5, 0.0, -1.0, 0.0, 0.5, 0.0]
    watchdog:
      max_position_error: 0.5
    # Identification trials (ilc identify): a seeded multisine added to the memory on the chosen
    # trials, recorded in the bag (ilc.excitation); settable at run time
    # (ros2 param set /ilc_controller excitation.kind multisine).
    # excitation:
    #   kind: none                   # none | multisine
    #   trials: [0]                  # trial indices that carry it; [0]: every trial
    #   amplitude: 0.0               # peak per joint, N m; 0 (default) = 2 % of effort_limit: 6 N m per joint
    #   band_hz: [0.5, 20.0]         # Hz, at most the Nyquist frequency
    #   period: 2.0                  # s, a whole number of samples: lines every 1 / period Hz
    #   seed: 1
    #   ramp: 0.25                   # s of fade in and out
