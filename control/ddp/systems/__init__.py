"""Concrete GT-DDP problems: inverted pendulum, 16-state quadrotor flip, linear-quadratic game."""
