"""ilc_ros: what every node of the workspace shares over ROS, written once.

* ``qos``: the QoS profile of each topic, used on both of its ends;
* ``joint_states``: the serialized joint-state and effort-command encoders of the hot path;
* ``messages``: rclpy's message classes for the core's packing, builtin_interfaces from seconds;
* ``parameters``: a node's parameter table declared with descriptors, validated, every value shown;
* ``node_main``: the one ``main()`` skeleton (executor, Ctrl-C and SIGTERM, clean shutdown);
* ``ros_domain``: a ROS_DOMAIN_ID of its own for a test or a benchmark;
* ``deferred_service``: a service answered later, from another callback;
* ``rclpy_workarounds``: the one place that goes around rclpy's public API (a deferred
  answer), checked against the rclpy version it was measured on.

It imports rclpy, never the core (``ilc_core``): the simulator uses it without scipy.
"""

__version__ = "0.1.0"
