# ilc_controller's trajectory_trials for the oh_1988 arm behind a joint_trajectory_controller
# (the simulator's stand-in: params/sim_oh_1988.yaml + params/sim_oh_1988_jtc.yaml; a real arm:
# its own JTC). Each trial: the learner's mu (params/oh_bien_suh_1988_two_link_jtc.yaml), the
# reset, q_d + mu as one JointTrajectory on joint_trajectory_controller/joint_trajectory, the
# joint_states recorded onto the 2.5 ms grid, the bag, trial_finished.
/**/ilc_trajectory_trials:
  ros__parameters:
    joints: [joint1, joint2]
    sample_period: 0.0025            # the grid of the reference and the memory (= the arm's joint_states period here)
    reference:
      type: oh_1988_eq28             # the cubic (28), 1 s, 401 samples
    trajectory:
      controller: joint_trajectory_controller   # topic joint_trajectory_controller/joint_trajectory
      point_period: 0.01             # a point every 4 samples (trajectory_points.py: why 10 ms)
      start_lead: 0.5                # s of robot time from the last joint state to the start
      settle_time: 0.5               # s from the start to the first point q_d(0) + mu(0): the arm settles there first
    reset:
      mode: service                  # sim_bridge/reset; a real arm: trajectory (a move, then settle)
      move_duration: 2.0
      settle_time: 0.5
      tolerance: 0.002
    watchdog:
      state_timeout: 0.5
