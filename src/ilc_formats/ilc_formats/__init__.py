"""ilc_formats: ROS 2 data formats in plain Python (no rclpy), shared by the core and every node.

* ``joint_state_cdr``: sensor_msgs/JointState as serialized CDR bytes (the lockstep hot path,
  and the trial bags' fast reader);
* ``stamps``: seconds <-> (sec, nanosec), a serialized rosgraph_msgs/Clock;
* ``parameter_files``: ROS 2 parameter files read as rcl reads them, typed access to the values;
* ``parameter_table``: a node's parameters declared once as a table (name, default, description,
  constraints), checked without ROS; ``ilc_ros.parameters`` declares such a table on a node;
* ``errors``: ``ILCInputError``, the one error for refused input.
"""

__version__ = "0.1.0"
