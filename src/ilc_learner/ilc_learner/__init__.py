"""ilc_learner: iterative learning control for ROS 2 robot arms.

The mathematics lives in ``ilc_learner.core`` (no ROS imports); the node and
the command-line tools are thin shells around it.
"""

__version__ = "0.1.0"
