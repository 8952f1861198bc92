# ilc_controller for the simulator's oh_1988 robot (params/sim_oh_1988.yaml):
# Oh, Bien, Suh 1988 Example 2, the two-link arm following the cubic (28), 2.5 ms. The
# learned u_k is added to the effort of a PD with the modelled gravity G(q) of (27)
# (Table I modelled values) -- the paper's tau^N, reduced to its gravity part, plus a PD
# that keeps the arm stable before anything is learned.
/**/ilc_controller:
  ros__parameters:
    joints: [joint1, joint2]
    sample_period: 0.0025
    controller:
      type: joint_pd
      kp: [300.0, 100.0]             # N m/rad
      kd: [28.0, 6.0]                # N m s/rad (about 0.7 damping on the arm's inertia at theta_D(0))
      effort_limit: [60.0, 30.0]     # N m, as the simulator's
      injection: effort
      gravity_compensation: two_link_1988   # G(q) of (27), ilc_core.models.terms
      gravity_model: {mass1: 1.8, mass2: 2.2, length: 0.45, gravity: 9.81}   # Table I, modelled
    reference:
      type: oh_1988_eq28             # 1 s, 401 samples
    watchdog:
      max_position_error: 0.5
    # Identification trials (ilc identify): a seeded multisine added to the memory on the chosen
    # trials, recorded in the bag (ilc.excitation); settable at run time
    # (ros2 param set /ilc_controller excitation.kind multisine).
    # excitation:
    #   kind: none                   # none | multisine
    #   trials: [0]                  # trial indices that carry it; [0]: every trial
    #   amplitude: 0.0               # peak per joint, N m; 0 (default) = 2 % of effort_limit: [1.2, 0.6] N m
    #   band_hz: [0.5, 20.0]         # Hz, at most the Nyquist frequency
    #   period: 2.0                  # s, a whole number of samples: lines every 1 / period Hz
    #   seed: 1
    #   ramp: 0.25                   # s of fade in and out
