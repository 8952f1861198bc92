"""sim_bridge: a PyBullet simulator node for torque-controlled arms."""
