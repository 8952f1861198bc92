# sim_bridge parameters for robot deluca_ulivi_1992_elastic.
# De Luca & Ulivi 1992 two-link arm with elastic joints, eq. (13), (16)-(17), no damping.
# joint1/joint2 = link angles q (what the learner tracks), motor1/motor2 = motor angles theta
# (link-referred, what the motor PD of eq. (15) feeds back). Efforts are commanded to motor1/motor2.
# 2.5 ms control period (T_c of the paper), 10 physics substeps of 250 us for the k = 29800/14210 springs.
# Units: s, rad, rad/s, N m. Per-joint lists follow joint_names, except effort_limits
# (actuated_joint_names). Both name lists are checked against the robot at start-up.
/**/sim_bridge:
  ros__parameters:
    robot: deluca_ulivi_1992_elastic            # registry name (sim_bridge/robots.py) or an absolute path to a .urdf
    joint_names: [joint1, joint2, motor1, motor2]
    actuated_joint_names: [motor1, motor2]
    stepping_mode: lockstep          # lockstep: one step per effort command | realtime: step on a wall-clock timer
    control_period: 0.0025           # s, the period of one step() (400e-6, 2.5e-3 or 10e-3 in the papers)
    substeps: 10                      # physics steps per control period (physics step = control_period / substeps)
    gravity: [0.0, 0.0, -9.81]       # m/s^2, world frame; the planar arms move in the x-z plane
    base_position: [0.0, 0.0, 0.0]   # m
    base_orientation: [0.0, 0.0, 0.0, 1.0]  # quaternion x y z w
    fixed_base: true
    initial_positions: [0.0, 0.0]   # rad: 2 values = link angles q (motors start at the static equilibrium theta = q + K^-1 e1(q)),
    # or 4 values in joint_names order. q = 0: arm horizontal, maximum gravity load (paper, Sec. 5)
    effort_limits: [10000.0, 5000.0]   # N m at the motor, link-referred (the paper has none; set out of the way)
    command_timeout: 0.05            # s of simulation time; an older effort command is dropped to 0 N m (<= 0: never)
    gravity_compensation_fraction: 0.0   # share of gravity carried by springs: the paper's 90 % is a design assumption for the gains, not in its simulation
    disturbances:                    # all off by default; every key is listed so the node can declare it
      measurement_noise:             # Gaussian noise on the published positions/velocities
        enabled: false
        position_std: [0.0, 0.0, 0.0, 0.0]   # rad
        velocity_std: [0.0, 0.0, 0.0, 0.0]   # rad/s
        seed: 0                      # numpy Generator seed; re-used at every reset -> repeatable trials
      quantisation:                  # converter resolution of the 1989 arm
        enabled: false
        position_bits: 16            # resolver: 2^16 counts per 2 pi rad
        velocity_bits: 11            # tachometer: 2^11 counts per velocity_full_scale ...
        velocity_full_scale: 1.0     # ... = 1 rad/s (step 1/2048 rad/s, clipped at +-1 rad/s); <= 0: no clip
      external_torque:               # tau = offset + amplitude sin(2 pi frequency t + phase), t = sim time
        enabled: false
        offset: [0.0, 0.0, 0.0, 0.0]      # N m
        amplitude: [0.0, 0.0, 0.0, 0.0]   # N m
        frequency: [0.0, 0.0, 0.0, 0.0]   # Hz
        phase: [0.0, 0.0, 0.0, 0.0]       # rad
      friction:                      # joint friction on top of the robot's own damping
        enabled: false
        model: smooth                # smooth (tanh + Stribeck) | stick_slip (exact sticking, time-stepping)
        viscous: [0.0, 0.0, 0.0, 0.0]     # N m s/rad
        coulomb: [0.0, 0.0, 0.0, 0.0]     # N m
        static: [0.0, 0.0, 0.0, 0.0]      # N m, >= coulomb (breakaway)
        smoothing_velocity: 0.01     # rad/s, tanh width (smooth)
        stribeck_velocity: 0.05      # rad/s, decay of static to Coulomb level (smooth)
        stick_velocity: 0.0001       # rad/s, below this the static level holds (stick_slip)
