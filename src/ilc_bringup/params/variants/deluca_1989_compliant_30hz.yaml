# The simulated 1989 arm with a compliant drive: a 30 Hz transmission mode (zeta = 0.05) between
# the commanded and the acting torque of both joints, and the same mode in the certificate's
# model set, so that `ilc simulate` shows what `ilc analyze` predicts for it:
#   ilc analyze  params/deluca_paesano_ulivi_1989.yaml params/variants/deluca_1989_compliant_30hz.yaml
#   ilc simulate params/deluca_paesano_ulivi_1989.yaml params/variants/deluca_1989_compliant_30hz.yaml --trials 40
# Other modes: --set plant.unmodelled_modes.frequency_hz=[40.0] (and the certificate's alike).
/**:
  ros__parameters:
    scenario:
      name: deluca_paesano_ulivi_1989_compliant_30hz
      description: "De Luca, Paesano, Ulivi 1989 on an arm with a 30 Hz transmission mode (zeta 0.05)"
      trials: 40
    plant:
      unmodelled_modes:              # modes in series between commanded and acting torque, every joint
        frequency_hz: [30.0]
        damping: [0.05]
    certificate:
      unmodelled_modes:
        frequency_hz: [30.0]
        damping: [0.05]
