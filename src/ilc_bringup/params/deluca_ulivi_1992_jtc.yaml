# De Luca & Ulivi 1992's elastic-joint arm as a POSITION-CONTROLLED arm behind a
# joint_trajectory_controller (JTC): the paper's scheme (Fig. 1: mu added to the link position
# reference of a motor PD) is what such an arm allows, a reference and nothing else. Each trial
# the runner (ilc_controller trajectory_trials,
# params/trajectory_trials_deluca_ulivi_1992_elastic.yaml) sends q_d + mu as one
# JointTrajectory; the simulator's stand-in for the JTC and the arm's servo
# (params/sim_deluca_ulivi_1992_elastic_jtc.yaml) runs the motor PD with the gains (19) on it,
# WITHOUT the paper's gravity terms (e1(q_d), K^-1 e1(q_d)) and damping the error to the
# setpoint's velocity (K_D (vdot - thetadot), the paper's (15) has -K_D thetadot): the links sag,
# and lag less. The loop the law learns through is modelled as that servo (controller.servo
# position_servo) with controller.kp / kd = the servo's gains (servo.kp / servo.kd), so that the
# certificate (linearised at q = 0, where the gravity terms vanish anyway) describes the
# stand-in; a real arm's servo is unknown: identify its loop from trials (ilc identify) and
# certify on that (plant.identified) instead. The law is the paper's, mu_{k+1} = alpha[e_k] +
# beta[mu_k]; its filters are designed on this servo's loop (below). The native route is
# params/deluca_ulivi_1992.yaml, kept as it is.
#
#   ilc analyze  params/deluca_ulivi_1992_jtc.yaml
/**:
  ros__parameters:
    scenario:
      name: deluca_ulivi_1992_jtc
      description: "De Luca & Ulivi 1992 elastic-joint arm behind a joint_trajectory_controller (stand-in motor servo), learning on the link reference, filters (20)"
      trials: 8
    joints: [joint1, joint2]         # the link angles, named as the simulator publishes them
    sample_period: 0.0025            # T_c
    plant:
      model: elastic_arm_1992
      a: [11.743, 2.7, 2.4817, 70.656, 23.296, 0.1456, 189.17, 52.928]   # a1..a8, (16)
      stiffness: [29800.0, 14210.0]  # k1, k2, N m/rad, (17)
      gravity_scale: 1.0             # full gravity e1(q) in the simulated arm
      initial_deformation: false     # "starts at rest from q0 = 0, with no initial joint deformation"
      linearisation_point: [0.0, 0.0]
    controller:
      kp: [24000.0, 5300.0]          # = servo.kp of the stand-in (K_P of (19)), N m/rad, on the motors
      kd: [1800.0, 450.0]            # = servo.kd (K_V of (19)), N m s/rad
      injection: position_reference
      servo: position_servo          # u = K_P (v - theta) + K_D (vdot - thetadot), no gravity terms: the stand-in's servo
    simulation:
      integrator: rk2                # "2nd order Runge-Kutta ... T_s = 0.0025 sec"
      substeps: 1
    reference:
      type: quintic                  # eq. (22): 0 -> 1 rad in 1 s, both links, held to 1.5 s
      start: [0.0, 0.0]
      final: [1.0, 1.0]
      move_time: 1.0
      duration: 1.5
    law:
      # Not the paper's filters (20): they are designed on the paper's loop w(s) (the motor PD
      # (15) damping the motor's velocity alone); on this servo's loop, which also damps toward
      # the setpoint's velocity, they may diverge (ilc analyze: |beta - alpha w| up to 200 at
      # 22 Hz; ilc simulate: the error grows from trial 2 and the arm is lost by trial 5).
      # Instead, as for the 1988 arm: beta = a zero-phase 4 Hz low pass, alpha = that low pass on
      # the error led by 30 ms (the loop's phase lag below its first mode, about 6.7 Hz at
      # joint1). ilc analyze: largest |beta - alpha w| 0.44 (joint1) and 0.38 (joint2),
      # converges; on the paper's PD too (0.79, 0.83). ilc simulate: rms error 8 / 1 = 0.11,
      # 0.07, at the floor the trial's start from rest leaves (the stand-in has no gravity
      # model: the engine's trial starts at q_d(0) unsettled).
      type: reference_learning
      alpha:
        type: cascade
        stages: [lead, lowpass]
        lead:
          type: time_lead
          seconds: 0.03
        lowpass:
          type: windowed_sinc
          cutoff_hz: 4.0
          taps: 151
          window: hann
      beta:
        type: windowed_sinc
        cutoff_hz: 4.0
        taps: 151
        window: hann
    certificate:
      margin: 0.7071067811865476
      max_lifted_samples: 100000     # matrix-free lifted test up to this trial length (601 here); 0 = off
