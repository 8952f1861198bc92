# The oh_1988 arm as a position-controlled arm behind a joint_trajectory_controller: give this
# file AFTER params/sim_oh_1988.yaml (--params-file sim_oh_1988.yaml --params-file
# sim_oh_1988_jtc.yaml), which defines the robot; this one only switches the command interface.
# (robot is repeated so that this file alone cannot configure another arm.)
# The simulator then takes trajectory_msgs/JointTrajectory on
# joint_trajectory_controller/joint_trajectory, samples it as ros2_controllers'
# joint_trajectory_controller does and runs the arm's own position servo, a PD per joint, every
# step: a stand-in for the controller and the arm's inner loop (sim_bridge/trajectory_servo.py).
# Units: N m/rad, N m s/rad.
/**/sim_bridge:
  ros__parameters:
    robot: oh_1988
    stepping_mode: realtime          # the controller runs on its manager's clock: lockstep is refused
    realtime_factor: 1.0             # > 1 runs faster than wall time; the motion depends on simulation time only
    command:
      interface: joint_trajectory_controller
      controller: joint_trajectory_controller   # topic joint_trajectory_controller/joint_trajectory
      joints: [joint1, joint2]       # the controller's joints
    servo:
      # A stiff inner loop that stays stable at the 2.5 ms period on the coupled inertia M(q)
      # (closed-loop modes about 8 Hz, damping >= 0.47 over q2 in [-1.5, 0.8] rad; discrete
      # spectral radius 0.96). No gravity model: the arm sags about g(q) / kp (<= 10 mrad at
      # joint1), which the learning takes out with the rest of the servo's lag.
      kp: [2000.0, 500.0]
      kd: [80.0, 8.0]
      fed_back_joints: [joint1, joint2]
