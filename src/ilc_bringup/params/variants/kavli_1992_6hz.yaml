# Kavli's second experiment: B and the low pass in L widened to 6 Hz. The paper's
# criterion left the unit circle between ~3 and 9 Hz and oscillations of ~7 Hz grew.
/**:
  ros__parameters:
    scenario:
      name: kavli_1992_6hz
      description: "Kavli 1992 with 6 Hz filters"
    law:
      learning_filter:
        lowpass:
          cutoff_hz: 6.0
      memory_filter:
        cutoff_hz: 6.0
