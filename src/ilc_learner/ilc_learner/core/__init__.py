"""The ILC engine: filters, update laws, convergence certificates and plant models.

Plain numpy/scipy; nothing here imports rclpy, so it runs and tests in
milliseconds and can be used from a notebook or on a bag directory offline.
"""
