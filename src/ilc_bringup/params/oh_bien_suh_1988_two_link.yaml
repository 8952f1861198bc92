# Oh, Bien, Suh 1988, Example 2: continuous-path control of the two-link arm (27) in a
# vertical plane, true parameters of Table I; the nominal torque tau^N comes from the
# modelled parameters and the learned u_k is added to it; desired joint paths (28),
# tolerance 1 deg. Initial model (30)-(31): A~_0 = [[0, I], [0, 0]], B~_0 = D~^-1(theta^D(t)).
/**:
  ros__parameters:
    scenario:
      name: oh_bien_suh_1988_two_link
      robot: oh_1988                 # ilc run: params/sim_oh_1988.yaml + params/controller_oh_1988.yaml
      description: "Oh, Bien, Suh 1988 Example 2 - two-link arm, tau = tau^N(modelled) + u_k, RLS + inverse model"
      trials: 20                     # "twenty iterative operations"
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
    simulation:
      input_hold: foh
      integrator: rk4
    reference:
      type: oh_1988_eq28
    law:
      type: oh_bien_suh
      initial_A_model: pd_closed_loop          # [[0, I], [0, 0]] (30): no PD here (controller.kp/kd, as ilc run gives the robot's)
      initial_B_model: modeled_inverse_inertia # [0; D~^-1(theta^D(t))], (30)
      initial_covariance: 100000.0             # S_0 = diag(100000, ...), (31)
      forgetting: 0.93                         # alpha_k^i = 0.93, (31)
      regression: difference         # the arm is not linear in (x, u): regress successive differences
      forgetting_form: paper
