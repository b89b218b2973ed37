# Habitat-like sensor and actuation noise (schema: mjnav.sim.envs.SimConfig).
defaults:
  - default
noise:
  actuation_frac: 0.05
  depth_frac: 0.01
  gps_m: 0.05
  compass_deg: 1.0
