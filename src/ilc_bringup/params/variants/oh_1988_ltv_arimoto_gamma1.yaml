# Arimoto's D-type law u+ = u + Gamma e' on the output y = x2 with the dynamics known:
# Gamma = 1 makes I - C B Gamma = 0, "the best convergence rate" (paper: 0.06 after 10 iterations).
/**:
  ros__parameters:
    scenario:
      name: oh_1988_ltv_arimoto_gamma1
      description: "Oh, Bien, Suh 1988 Example 1, Arimoto D-type, Gamma = 1"
    law:
      type: arimoto
      d_gain: 1.0
      output: velocity
