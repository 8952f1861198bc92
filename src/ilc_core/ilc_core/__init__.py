"""ilc_core: the ROS-free engine of iterative learning control for robot arms.

Plain numpy/scipy: nothing here imports rclpy or a generated message package, so it
runs and tests in milliseconds and works from a notebook, a laptop with pip, or on a
directory of trial bags offline.

* the mathematics: ``trial`` (TrialData, Memory), ``systems``, ``filters``, ``laws``,
  ``certificate``, ``lifted``, ``time_varying``, ``models`` (the papers' plants),
  ``trajectories``, ``control`` (feedback laws), ``simulation`` (trials on a numpy plant);
* ``scenario``: parameter files -> plant, law, certificate, learning run, plots;
* ``trial_bag``: one rosbag2 bag per trial, written and read with rosbags;
* ``memory_message``: a Memory as ilc_msgs/FeedforwardMemory for any message classes;
* ``cli`` and ``commands``: the offline ``ilc`` command.
"""

__version__ = "0.1.0"
