# Arimoto's D-type law with Gamma = 2, the best choice for the assumed B~_0 = [0; 0.5]
# (paper: max error 0.21 after 10 iterations); on the true system |1 - C B Gamma| = 1.
/**:
  ros__parameters:
    scenario:
      name: oh_1988_ltv_arimoto_gamma2
      description: "Oh, Bien, Suh 1988 Example 1, Arimoto D-type, Gamma = 2"
    law:
      type: arimoto
      d_gain: 2.0
      output: velocity
