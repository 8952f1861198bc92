"""ilc_controller: PD control with a learned feedforward input, and the trial runner."""
