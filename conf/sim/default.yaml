# The simulator (schema: mjnav.sim.envs.SimConfig). Thesis table A.1 and L2M's sensor height.
agent:  # the body (sim.agent.body: radius, height, success distance) is mjnav.geometry.Body's
  hfov_deg: 79.0
  width: 128
  height: 128
  forward_m: 0.25
  turn_deg: 10.0
  timestep_s: 0.05
  action_substeps: 8
  max_depth_m: 10.0
noise:  # all off, as in the thesis
  actuation_frac: 0.0
  depth_frac: 0.0
  gps_m: 0.0
  compass_deg: 0.0
modalities: [depth, semantic]
num_workers: 2
cull: true
max_episode_steps: 500
