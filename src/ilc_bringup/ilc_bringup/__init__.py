"""ilc_bringup: a learning run over ROS. The composed simulator + controller process, the launch
files, and ``ilc run``. The only package that may use several node packages at once."""

__version__ = "0.1.0"
