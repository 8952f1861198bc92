# Oh, Bien, Suh 1988: "An iterative learning control method with application for the
# robot manipulator", Example 1: the linear periodic system (19), desired state (20),
# tolerance 0.005. Recursive least squares over trials with time frozen (eqs. 8-10) plus
# the estimated inverse model (14)-(15), from the poor initial model (21)-(22).
#
#   ilc simulate params/oh_bien_suh_1988_ltv.yaml
#   Arimoto's D-type law for comparison (true B, Gamma = 1; modelled B, Gamma = 2):
#     ilc simulate params/oh_bien_suh_1988_ltv.yaml params/variants/oh_1988_ltv_arimoto_gamma1.yaml
#     ilc simulate params/oh_bien_suh_1988_ltv.yaml params/variants/oh_1988_ltv_arimoto_gamma2.yaml
/**:
  ros__parameters:
    scenario:
      name: oh_bien_suh_1988_ltv
      description: "Oh, Bien, Suh 1988 Example 1 - linear periodic system, RLS + inverse model"
      trials: 10
      tolerance: 0.005               # epsilon* of Problem (P)
      tolerance_on: state            # the n-dimensional max-norm of x - x^D, eq. (4)
    joints: [x]                      # one channel: position x1, velocity x2
    sample_period: 0.001
    plant:
      model: ltv_1988                # x' = [[0, 1], [-(2 + 5t), -(3 + 2t)]] x + [0; 1] u, eq. (19)
    simulation:
      input_hold: foh                # the learned input is interpolated between samples
      integrator: rk4
    reference:
      type: oh_1988_eq20             # x1 = t^3 (4 - 3t), x2 = 12 t^2 (1 - t)
    law:
      type: oh_bien_suh
      initial_A: [0.0, 1.0, 0.0, 0.0]     # A~_0 of (21), row by row
      initial_B: [0.0, 0.5]               # B~_0 of (21)
      initial_covariance: 10000.0         # S_0 = diag(10000, 10000, 10000), (22)
      forgetting: 1.0                     # alpha_k^i = 1, (22)
      regression: absolute                # the paper's y = theta^T psi, exact for a linear plant
      forgetting_form: paper
