# Convergence certificate of one joint's learning update against one plant model.
#
# The contraction is |beta(jw) - alpha(jw) w(jw)| (De Luca, Paesano, Ulivi 1989,
# eq. 6; Kavli 1992, eq. 12 writes |B - L P|): the iteration shrinks every
# frequency where it is below 1.

string joint_name
# Name of the plant model in the set (e.g. "centred", "extended"); empty for a single model.
string model_name

uint8 VERDICT_UNKNOWN = 0
uint8 VERDICT_CONVERGES_MONOTONICALLY = 1
uint8 VERDICT_CONVERGES = 2
uint8 VERDICT_MAY_DIVERGE = 3
uint8 verdict

# Frequency-domain test over a grid up to the Nyquist frequency.
float64 max_contraction
float64 max_contraction_hz
FrequencyBand[] bands_above_one
# Bands above the chosen margin (ConvergenceCertificate.margin_threshold).
FrequencyBand[] bands_above_margin

# Finite-trial test on the lifted trial-to-trial map of the actual trial length
# (NaN when not computed): spectral radius < 1 means convergence, largest
# singular value < 1 means monotone convergence in the 2-norm.
float64 lifted_spectral_radius
float64 lifted_max_singular_value
