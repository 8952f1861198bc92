# sim_bridge parameters for robot deluca_1989.
# De Luca, Paesano, Ulivi 1989: joints 2 and 3 of the geared arm, J = 82.5/26 kg m^2, D = 130/100 N m s/rad.
# 400 us DSP loop of the paper. 0 rad = links stretched upward.
# Units: s, rad, rad/s, N m. Per-joint lists follow joint_names, except effort_limits
# (actuated_joint_names). Both name lists are checked against the robot at start-up.
/**/sim_bridge:
  ros__parameters:
    robot: deluca_1989            # registry name (sim_bridge/robots.py) or an absolute path to a .urdf
    joint_names: [joint2, joint3]
    actuated_joint_names: [joint2, joint3]
    stepping_mode: lockstep          # lockstep: one step per effort command | realtime: step on a wall-clock timer
    control_period: 0.0004           # s, the period of one step() (400e-6, 2.5e-3 or 10e-3 in the papers)
    substeps: 1                      # physics steps per control period (physics step = control_period / substeps)
    gravity: [0.0, 0.0, -9.81]       # m/s^2, world frame; the planar arms move in the x-z plane
    base_position: [0.0, 0.0, 0.0]   # m
    base_orientation: [0.0, 0.0, 0.0, 1.0]  # quaternion x y z w
    fixed_base: true
    initial_positions: [0.0, 0.0]   # rad, joint_names order; 0 = stretched upward (the centre of the paper's +-80 deg motion)
    effort_limits: [457.0, 275.0]   # N m: 10 A (assumed amplifier limit) x K_M of Table 1
    command_timeout: 0.05            # s of simulation time; an older effort command is dropped to 0 N m (<= 0: never)
    gravity_compensation_fraction: 0.9   # share of gravity carried by springs: springs carry 90 % of gravity (paper); the rest acts on the joints
    perturbation:                    # the true arm vs Table 1 (the design never sees these); 1.0 = Table 1
      inertia_scale: 1.0             # > 0, factor on J_i (one for all joints or [joint2, joint3]); via the rotor armature
      damping_scale: 1.0             # > 0, factor on D_i (one for all joints or [joint2, joint3])
      # e.g. params/sim_deluca_1989_perturbed.yaml: inertia_scale [1.3, 0.75], damping_scale [0.8, 1.25]
    disturbances:                    # all off by default; every key is listed so the node can declare it
      measurement_noise:             # Gaussian noise on the published positions/velocities
        enabled: false
        position_std: [0.0, 0.0]   # rad
        velocity_std: [0.0, 0.0]   # rad/s
        seed: 0                      # numpy Generator seed; re-used at every reset -> repeatable trials
      quantisation:                  # converter resolution of the 1989 arm
        enabled: false
        position_bits: 16            # resolver: 2^16 counts per 2 pi rad
        velocity_bits: 11            # tachometer: 2^11 counts per velocity_full_scale ...
        velocity_full_scale: 1.0     # ... = 1 rad/s (step 1/2048 rad/s, clipped at +-1 rad/s); <= 0: no clip
      external_torque:               # tau = offset + amplitude sin(2 pi frequency t + phase), t = sim time
        enabled: false
        offset: [0.0, 0.0]      # N m
        amplitude: [0.0, 0.0]   # N m
        frequency: [0.0, 0.0]   # Hz
        phase: [0.0, 0.0]       # rad
      friction:                      # joint friction on top of the robot's own damping
        enabled: false
        model: smooth                # smooth (tanh + Stribeck) | stick_slip (exact sticking, time-stepping)
        viscous: [0.0, 0.0]     # N m s/rad
        coulomb: [0.0, 0.0]     # N m
        static: [0.0, 0.0]      # N m, >= coulomb (breakaway)
        smoothing_velocity: 0.01     # rad/s, tanh width (smooth)
        stribeck_velocity: 0.05      # rad/s, decay of static to Coulomb level (smooth)
        stick_velocity: 0.0001       # rad/s, below this the static level holds (stick_slip)
