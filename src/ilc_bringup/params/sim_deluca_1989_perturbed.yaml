# The "true arm differs from Table 1" case of the tuning walk-through: the simulated 1989 arm's
# true joint inertia and damping are perturbed from the Table 1 values (J = 82.5, 26 kg m^2,
# D = 130, 100 N m s/rad) that the scenario files state and the design tools are given, so that
# identification and design are tried on an arm they do not know exactly:
#   true J = 1.3 x 82.5 = 107.25, 0.75 x 26 = 19.5 kg m^2;  true D = 0.8 x 130 = 104, 1.25 x 100 = 125 N m s/rad.
# Meant to be given AFTER params/sim_deluca_1989.yaml (a later file overrides the keys it names):
#   --ros-args --params-file params/sim_deluca_1989.yaml --params-file params/sim_deluca_1989_perturbed.yaml
/**/sim_bridge:
  ros__parameters:
    perturbation:
      inertia_scale: [1.3, 0.75]    # joint2, joint3 (joint_names order)
      damping_scale: [0.8, 1.25]
