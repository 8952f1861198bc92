# Oh, Bien, Suh 1988, Example 2 on a noisy arm: oh_bien_suh_1988_two_link.yaml (the two-link
# arm (27), Table I, tau = tau^N(modelled) + u_k, RLS + inverse model) with the non-repeating
# parts of a real arm (noise.*): sensor noise and 16/11-bit quantisation, a band-limited
# disturbance torque that differs in every trial, a random start-pose error, drawn for trial k
# from numpy.random.default_rng([noise.seed, k]); `ilc run` forwards the same keys to the
# simulator. A real arm does not run open loop: the joint PD of the simulated robot
# (params/controller_oh_1988.yaml, as `ilc run` gives it) closes the loop here too; without it a
# disturbance of 0.1 N m drifts joint 2 by a radian in the 1 s trial.
#
#   ilc simulate params/oh_bien_suh_1988_two_link_noisy.yaml --trials 40
/**:
  ros__parameters:
    scenario:
      name: oh_bien_suh_1988_two_link_noisy
      robot: oh_1988                 # ilc run: params/sim_oh_1988.yaml + params/controller_oh_1988.yaml
      description: "Oh, Bien, Suh 1988 Example 2 on a noisy arm - PD, sensor noise, 16/11-bit quantisation, trial-varying disturbance torque, start-pose error"
      trials: 40                     # long enough to sit at the floor for many trials
      tolerance: 0.017               # 1 deg, eq. (29)
      tolerance_on: position
    joints: [joint1, joint2]
    sample_period: 0.001
    plant:
      model: two_link_1988
      coriolis: derived              # eq. (27) as printed has the wrong sign on 1/2 m2 s2 l^2 theta2'^2
      true_arm:                      # Table I, true values
        mass1: 2.0
        mass2: 2.0
        length: 0.5
        gravity: 9.81
      modeled_arm:                   # Table I, modelled values
        mass1: 1.8
        mass2: 2.2
        length: 0.45
        gravity: 9.81
    controller:
      nominal_torque: modeled        # tau^N from the modelled Newton-Euler equations
      kp: [300.0, 100.0]             # N m/rad, the simulated robot's PD (controller_oh_1988.yaml)
      kd: [28.0, 6.0]                # N m s/rad
    noise:
      # The parts of a trial that do not repeat, sized for this arm (the paper names no sensors):
      # - the converters of the 1989 arm as a typical pair: a 16-bit resolver (2 pi / 2^16 =
      #   9.59e-5 rad per count) and an 11-bit tachometer (1 / 2^11 = 4.88e-4 rad/s per count),
      #   with white noise of about one count on each;
      # - a disturbance torque band-limited to 0.5-5 Hz (friction varying along the path from trial
      #   to trial: the joints move about 1 rad/s, so 0.5-5 Hz is friction varying over 0.2-2 rad
      #   of travel; the 1 s trial sees no slower variation except as an offset). Its std, 0.5 and
      #   0.11 N m, is 3 % of the motion's peak torque (17.1 and 3.7 N m, mostly gravity; 60 % and
      #   30 % of the RMS of its varying part, 0.85 and 0.36 N m). With the PD it makes a
      #   non-repeating error of about 1e-3 rad per joint, 6 % of the paper's 1 deg tolerance;
      # - a start-pose error of 0.01 deg (1.75e-4 rad), about two resolver counts.
      seed: 1
      position_std: [9.587e-05]              # rad, one resolver count (2 pi / 2^16)
      velocity_std: [4.883e-04]              # rad/s, one tachometer count (1 / 2^11)
      position_resolution: 9.587379924285257e-05   # rad, 2 pi / 2^16
      velocity_resolution: 4.8828125e-04     # rad/s, 1 / 2^11
      disturbance_std: [0.5, 0.11]           # N m, per joint
      disturbance_band_hz: [0.5, 5.0]        # Hz
      start_std: [1.745e-04]                 # rad, 0.01 deg
    simulation:
      input_hold: foh
      integrator: rk4
    reference:
      type: oh_1988_eq28
    law:
      type: oh_bien_suh
      initial_A_model: pd_closed_loop          # (30)'s double integrator closed by controller.kp/kd, the PD above
      initial_B_model: modeled_inverse_inertia # [0; D~^-1(theta^D(t))], (30)
      initial_covariance: 100000.0             # S_0 = diag(100000, ...), (31)
      forgetting: 0.93                         # alpha_k^i = 0.93, (31)
      regression: difference         # the arm is not linear in (x, u): regress successive differences
      forgetting_form: paper
    floor:                           # once a trial is at the noise floor (docs/noisy_arm.md)
      strategy: fixed_gain           # fixed_gain (the law as configured) | decreasing_gain | average | stop_at_floor
