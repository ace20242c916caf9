"""The reference signals a vehicle follows: waypoint schedules, trajectories, formation points."""
