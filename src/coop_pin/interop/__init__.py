"""Bridges to other simulators (optional extras): :mod:`coop_pin.interop.mujoco`."""
