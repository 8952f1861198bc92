# Kavli 1992: "Frequency domain synthesis of trajectory learning controllers for robot
# manipulators". Axis one of the ABB Trallfa TR4000 hydraulic robot, identified as three
# AR(4) closed-loop models (Table 1, 100 Hz); the learned offset is added to the reference
# (section 5.1): u_{k+1} = B u_k + L e_k (eq. 12) with B the 27-tap Hanning low pass of
# Table 2 (5 Hz) and L = B P_centred^-1 (section 4.2).
#
#   ilc analyze  params/kavli_1992.yaml
#   6 Hz filters: ilc analyze params/kavli_1992.yaml params/variants/kavli_1992_6hz.yaml
#   other arm position: --set plant.simulated_model=centred
/**:
  ros__parameters:
    scenario:
      name: kavli_1992
      description: "Kavli 1992 - TR4000 axis one, AR(4) models, 5 Hz zero-phase B and L = B P_centred^-1"
      trials: 8                      # Fig. 11: eight training cycles
    joints: [axis1]
    sample_period: 0.01              # 100 Hz
    plant:
      model: kavli_ar4_servo         # P(z) = z^-1 / (a0 + a1 z^-1 + ... + a4 z^-4)
      models: [centred, retracted, extended]
      ar:
        centred: [333.3, -1173.4, 1596.2, -991.8, 236.7]
        retracted: [111.8, -357.8, 455.0, -271.6, 63.6]
        extended: [651.5, -2301.3, 3093.2, -1871.5, 429.2]
      simulated_model: extended      # the largest error (Fig. 10)
      program_period: 0.0            # 0.05 interpolates the offset every 50 ms as the TR4000 did; 0 = off
      noise_std: 0.0                 # resolver units
    reference:
      type: kavli_1992               # fifth-order polynomial, 0.5 s delay, mirrored back (Fig. 9)
      delay: 0.5
    law:
      type: kavli
      learning_filter:               # L = B P_centred^-1: inverse model, then the low pass
        type: cascade
        stages: [inverse_model, lowpass]
        inverse_model:
          type: inverse_ar
          model: centred
        lowpass:
          type: windowed_sinc
          cutoff_hz: 5.0
          taps: 27
          window: hann
          window_definition: oppenheim_schafer   # regenerates Table 2
      memory_filter:
        type: windowed_sinc          # B: Table 2
        cutoff_hz: 5.0
        taps: 27
        window: hann
        window_definition: oppenheim_schafer
    certificate:
      margin: 0.7071067811865476     # 1/sqrt(2), section 2
      window: envelope               # amplitude/phase window spanned by the three models
      window_gain_factor: 1.0        # widen the window: gain x/÷ this factor ...
      window_phase_deg: 0.0          # ... and phase +/- this many degrees
      max_lifted_samples: 100000     # matrix-free lifted test up to this trial length (301 here); 0 = off
