# The Oh, Bien, Suh 1988 two-link arm (27) as a POSITION-CONTROLLED arm behind a
# joint_trajectory_controller (JTC): its own servo closes the loop, so the memory is an offset mu
# on the position reference, learned from the position error as De Luca & Ulivi 1992 learn it
# (law reference_learning: mu_{k+1} = alpha[e_k] + beta[mu_k]); each trial the runner
# (ilc_controller trajectory_trials, params/trajectory_trials_oh_1988.yaml) sends q_d + mu as one
# JointTrajectory. The loop the law learns through is the arm closed by the servo: here the
# simulator's stand-in (params/sim_oh_1988_jtc.yaml: a PD per joint, servo.kp / servo.kd, no
# gravity model), modelled by controller.kp / kd with those gains, so that the certificate
# describes the stand-in. A real arm's servo is unknown: identify its loop from trials
# (ilc identify) and certify on that (plant.identified), not on these numbers.
#
#   ilc analyze  params/oh_bien_suh_1988_two_link_jtc.yaml
#   ilc simulate params/oh_bien_suh_1988_two_link_jtc.yaml
# The law learns mu from the position error with the servo loop P = (kd s + kp) / (D_jj s^2 +
# kd s + kp) per joint as its certificate model (plant_spec: two_link_1988 with
# controller.injection position_reference).
/**:
  ros__parameters:
    scenario:
      name: oh_bien_suh_1988_two_link_jtc
      description: "Oh, Bien, Suh 1988 two-link arm behind a joint_trajectory_controller (stand-in servo PD), learning on the position reference"
      trials: 8
    joints: [joint1, joint2]
    sample_period: 0.0025            # the simulator's control period: joint_states every 2.5 ms
    plant:
      model: two_link_1988
      coriolis: derived
      true_arm: {mass1: 2.0, mass2: 2.0, length: 0.5, gravity: 9.81}     # Table I, true
      modeled_arm: {mass1: 1.8, mass2: 2.2, length: 0.45, gravity: 9.81}  # Table I, modelled: the certificate's inertia
    controller:
      kp: [2000.0, 500.0]            # = servo.kp of params/sim_oh_1988_jtc.yaml, N m/rad
      kd: [80.0, 8.0]                # = servo.kd, N m s/rad
      nominal_torque: none           # the servo has no model in it
      injection: position_reference
    simulation:
      input_hold: zoh
      integrator: rk4
    reference:
      type: oh_1988_eq28             # the cubic (28), 1 s
    law:
      type: reference_learning
      # alpha = beta's low pass on the error led by 10 ms (the servo loop's phase lag below its
      # ~8 Hz modes); alpha = 1 alone would exceed 1 near joint2's resonance (|P| > 1 there).
      # ilc analyze: largest |beta - alpha P| 0.19 (joint2, 4.7 Hz), converges; ilc simulate:
      # rms error 6 / 1 = 0.010 (joint1), 0.009 (joint2) on the engine's model.
      alpha:
        type: cascade
        stages: [lead, lowpass]
        lead:
          type: time_lead
          seconds: 0.01
        lowpass:
          type: windowed_sinc
          cutoff_hz: 5.0
          taps: 101
          window: hann
      beta:                          # zero-phase 5 Hz low pass: what the servo cannot follow is not learned
        type: windowed_sinc
        cutoff_hz: 5.0
        taps: 101
        window: hann
    certificate:
      margin: 0.7071067811865476
      max_lifted_samples: 100000
