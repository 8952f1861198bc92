# Kavli's robustness argument made concrete: the simulated servo has a 20 ms transport
# delay its AR(4) models lack, and the certificate's model set includes the delayed
# models. Combine with kavli_1992_6hz.yaml to see the wider filters fail.
/**:
  ros__parameters:
    scenario:
      description: "Kavli 1992 with a 20 ms unmodelled delay"
      trials: 20
    plant:
      unmodelled_delay: 0.02
    certificate:
      unmodelled_delay: 0.02
