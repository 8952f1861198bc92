# ilc_controller's trajectory_trials for De Luca & Ulivi 1992's elastic-joint arm behind a
# joint_trajectory_controller (the simulator's stand-in: params/sim_deluca_ulivi_1992_elastic.yaml
# + params/sim_deluca_ulivi_1992_elastic_jtc.yaml). The trajectory is the LINK reference
# q_d + mu (joint1, joint2); the arm's servo feeds back its motors. The learner's scenario:
# params/deluca_ulivi_1992_jtc.yaml.
/**/ilc_trajectory_trials:
  ros__parameters:
    joints: [joint1, joint2]         # the links
    sample_period: 0.0025            # T_c: the grid of the reference and the memory
    reference:
      type: quintic                  # (22): 0 -> 1 rad in 1 s, held to 1.5 s (601 samples)
      start: [0.0, 0.0]
      final: [1.0, 1.0]
      move_time: 1.0
      duration: 1.5
    trajectory:
      controller: joint_trajectory_controller
      point_period: 0.01             # a point every 4 samples (trajectory_points.py: why 10 ms)
      start_lead: 0.5
      settle_time: 0.5               # s from the start to the first point q_d(0) + mu(0): the arm settles there first
    reset:
      mode: service
    watchdog:
      state_timeout: 0.5
