# ilc_controller for the simulator's deluca_ulivi_1992_elastic robot: De Luca & Ulivi 1992,
# motor PD (2)/(15) with the gains (19) on the motors motor1/motor2, the memory mu added to
# the link position reference (Fig. 1), the quintic (22), T_c = 2.5 ms. The simulator names
# the links joint1/joint2 (the scenario file calls them link1/link2).
/**/ilc_controller:
  ros__parameters:
    joints: [joint1, joint2]
    actuated_joints: [motor1, motor2]
    sample_period: 0.0025
    controller:
      type: motor_pd
      fed_back_joints: [motor1, motor2]
      kp: [24000.0, 5300.0]          # K_P of (19), N m/rad
      kd: [1800.0, 450.0]            # K_V of (19), N m s/rad
      injection: position_reference
      gravity_compensation: elastic_arm_1992   # e1(q) and K_E of the plant.* below (ilc_core.models.terms)
    plant:
      a: [11.743, 2.7, 2.4817, 70.656, 23.296, 0.1456, 189.17, 52.928]   # (16): e1 uses a7, a8
      stiffness: [29800.0, 14210.0]  # (17)
      gravity_scale: 1.0
    reference:
      type: quintic                  # (22): 0 -> 1 rad in 1 s, held to 1.5 s (601 samples)
      start: [0.0, 0.0]
      final: [1.0, 1.0]
      move_time: 1.0
      duration: 1.5
    watchdog:
      max_position_error: 0.5
    # Identification trials (ilc identify): a seeded multisine added to the memory on the chosen
    # trials, recorded in the bag (ilc.excitation); settable at run time
    # (ros2 param set /ilc_controller excitation.kind multisine).
    # excitation:
    #   kind: none                   # none | multisine
    #   trials: [0]                  # trial indices that carry it; [0]: every trial
    #   amplitude: [1.0e-4, 1.0e-4]  # peak per joint, rad of reference offset: required here (no effort_limit
    #                                # to derive the default from; with one: 2 % of it / kp)
    #   band_hz: [0.5, 20.0]         # Hz, at most the Nyquist frequency
    #   period: 2.0                  # s, a whole number of samples: lines every 1 / period Hz
    #   seed: 1
    #   ramp: 0.25                   # s of fade in and out
