# The 1989 experiment with beta = 1 (no memory filter), and a 1.6 ms unmodelled delay in
# the certificate's model set: the paper saw small oscillations grow after ~10 trials.
/**:
  ros__parameters:
    scenario:
      name: deluca_paesano_ulivi_1989_beta_one
      description: "De Luca, Paesano, Ulivi 1989 with beta = 1"
      trials: 30
    law:
      beta:
        type: gain
        value: 1.0
    certificate:
      unmodelled_delay: 0.0016
