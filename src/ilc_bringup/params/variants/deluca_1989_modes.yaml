# The 1989 certificate with three transmission modes the Table 1 model lacks: a compliant drive
# between the PD's torque and the joint, H(s) = w^2/(s^2 + 2 zeta w s + w^2), inside the loop
# (the closed loop w changes as a real drive's would). Each pair of the two lists below is one
# more member of the model set. With beta = 1 add variants/deluca_1989_beta_one.yaml before it.
#   ilc analyze params/deluca_paesano_ulivi_1989.yaml params/variants/deluca_1989_modes.yaml
/**:
  ros__parameters:
    scenario:
      name: deluca_paesano_ulivi_1989_modes
      description: "De Luca, Paesano, Ulivi 1989 with 30, 40 and 60 Hz transmission modes in the model set"
    certificate:
      unmodelled_modes:
        frequency_hz: [30.0, 40.0, 60.0]
        damping: [0.05, 0.05, 0.05]
