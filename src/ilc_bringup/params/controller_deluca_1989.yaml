# ilc_controller for the simulator's deluca_1989 robot (params/sim_deluca_1989.yaml):
# De Luca, Paesano, Ulivi 1989, joints 2 and 3, PD of eq. (14) with the Table 1 gains,
# the learned torque added to the effort (eq. 2), the Fig. 5 trapezoids, 400 us.
#   install/ilc_controller/lib/ilc_controller/controller --ros-args --params-file params/controller_deluca_1989.yaml
# The keys joints, sample_period, controller.* and reference.* are those of
# params/deluca_paesano_ulivi_1989.yaml.
/**/ilc_controller:
  ros__parameters:
    joints: [joint2, joint3]
    sample_period: 0.0004
    controller:
      type: joint_pd
      kp_amp: [22.7, 47.2]           # A/rad (Table 1)
      kd_amp: [20.4, 12.3]           # A/(rad/s) (Table 1)
      torque_constant: [45.7, 27.5]  # N m/A: torque gains K_P K_M, K_D K_M
      effort_limit: [457.0, 275.0]   # N m, the simulator's 10 A amplifier limit
      injection: effort
    reference:
      type: back_and_forth_trapezoid
      unit: deg
      start: [-80.0, -80.0]
      travel: [160.0, 160.0]
      max_velocity: [50.0, 50.0]
      max_acceleration: [40.0, 50.0]
      final_hold: 0.1                # 9 s, 22,501 samples
    reset:
      mode: service
      service: sim_bridge/reset
    watchdog:
      state_timeout: 0.5
      max_position_error: 0.35       # rad (20 deg)
    trial:
      storage: mcap
    # Identification trials (ilc identify): a seeded multisine added to the memory on the chosen
    # trials, recorded in the bag (ilc.excitation); settable at run time
    # (ros2 param set /ilc_controller excitation.kind multisine).
    # excitation:
    #   kind: none                   # none | multisine
    #   trials: [0]                  # trial indices that carry it; [0]: every trial
    #   amplitude: 0.0               # peak per joint, N m; 0 (default) = 2 % of effort_limit: [9.14, 5.5] N m
    #   band_hz: [0.5, 20.0]         # Hz, at most the Nyquist frequency
    #   period: 2.0                  # s, a whole number of samples: lines every 1 / period Hz
    #   seed: 1
    #   ramp: 0.25                   # s of fade in and out
