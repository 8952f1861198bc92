# The De Luca & Ulivi 1992 elastic-joint arm behind a joint_trajectory_controller: give this file
# AFTER params/sim_deluca_ulivi_1992_elastic.yaml, which defines the robot; this one only
# switches the command interface. (robot is repeated so that this file alone cannot configure
# another arm.)
# The controller's joints are the links joint1, joint2 (the trajectory is the link reference);
# the arm's own servo feeds back the motors motor1, motor2 only and drives them, as the motor PD
# of eq. (15) of the paper does (sim_bridge/trajectory_servo.py, position_servo.py).
# Units: N m/rad, N m s/rad (link-referred motor side).
/**/sim_bridge:
  ros__parameters:
    robot: deluca_ulivi_1992_elastic
    stepping_mode: realtime          # the controller runs on its manager's clock: lockstep is refused
    realtime_factor: 1.0             # > 1 runs faster than wall time; the motion depends on simulation time only
    command:
      interface: joint_trajectory_controller
      controller: joint_trajectory_controller   # topic joint_trajectory_controller/joint_trajectory
      joints: [joint1, joint2]       # the links: what the trajectory positions are
    servo:
      # K_P, K_V of the paper's (19), on theta_d = the link setpoint, without the paper's gravity
      # terms e1(q_d) and K^-1 e1(q_d): the links sag (about 18 mrad at q = 0) and lag, and
      # the learning takes that out, as the paper's mu does.
      kp: [24000.0, 5300.0]
      kd: [1800.0, 450.0]
      fed_back_joints: [motor1, motor2]
