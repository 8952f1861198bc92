# De Luca & Ulivi 1992: "Iterative learning control of robots with elastic joints".
# Two-link arm with elastic joints in a vertical plane (eq. 13, parameters (16)-(17)),
# motor-side PD (15) with gains (19); the memory mu is added to the link position
# reference (Fig. 1): mu_k = alpha e_k + beta mu_{k-1}, filters (20), T_c = 2.5 ms.
#
#   ilc analyze  params/deluca_ulivi_1992.yaml
#   ilc simulate params/deluca_ulivi_1992.yaml --plot out/deluca_ulivi_1992.png
/**:
  ros__parameters:
    scenario:
      name: deluca_ulivi_1992
      robot: deluca_ulivi_1992_elastic  # ilc run: params/sim_deluca_ulivi_1992_elastic.yaml + params/controller_deluca_ulivi_1992_elastic.yaml
      description: "De Luca & Ulivi 1992 - elastic-joint two-link arm, motor PD, learning on the link reference, filters (20)"
      trials: 51                     # Figs. 5-8 show k = 1, 9, 18, 51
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
      kp: [24000.0, 5300.0]          # K_P of (19), N m/rad, on the motor angles
      kd: [1800.0, 450.0]            # K_V of (19), N m s/rad
      injection: position_reference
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
      type: reference_learning
      alpha:                         # (20), with the time lead T_d = 0.015 s
        joint1:
          type: transfer_function
          num: [1.0, 26.0, 1760.0, 16000.0]           # 10 (0.1 s + 1)(s^2 + 16 s + 1600)
          den: [0.01, 7.4, 2240.0, 160000.0]          # (0.01 s + 1)(s^2 + 640 s + 160000)
          lead: 0.015
        joint2:
          type: transfer_function
          num: [0.25, 6.5, 440.0, 4000.0]             # 2.5 (0.1 s + 1)(s^2 + 16 s + 1600)
          den: [0.01, 4.2, 720.0, 40000.0]            # (0.01 s + 1)(s^2 + 320 s + 40000)
          lead: 0.015
      beta:                          # (0.00025 s + 1)/(0.001 s + 1) (WCAM^(1))^4, same for both links
        type: cascade
        stages: [lead_lag, average]
        lead_lag:
          type: transfer_function
          num: [0.00025, 1.0]
          den: [0.001, 1.0]
        average:
          type: wcam                 # y(k) = (u(k-1) + u(k) + u(k+1)) / 3, eq. (21)
          order: 1
          repeats: 4
    certificate:
      margin: 0.7071067811865476
      max_lifted_samples: 100000     # matrix-free lifted test up to this trial length (601 here); 0 = off
