# Whether an update law will make the tracking error shrink, computed before
# the update is applied. The verdict is the worst over joints and plant models.

uint8 VERDICT_UNKNOWN = 0
uint8 VERDICT_CONVERGES_MONOTONICALLY = 1
uint8 VERDICT_CONVERGES = 2
uint8 VERDICT_MAY_DIVERGE = 3
uint8 verdict

# One line a user can act on, e.g. "may diverge: joint3 above 1 in 3.1-8.7 Hz".
string summary

# Margin the bands_above_margin refer to (Kavli uses 1/sqrt(2)).
float64 margin_threshold
# Largest contraction over all joints and models, and where.
float64 worst_contraction
float64 worst_contraction_hz
# 1 - worst_contraction: how far from the unit circle the worst case stays.
float64 contraction_margin

JointCertificate[] joints
