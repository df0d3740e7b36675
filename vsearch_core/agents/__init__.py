"""Learning searchers: the Nature-CNN encoder, temporal and spatial memory cores, heads, PPO.

`actor_critic.make_agent(kind, grid, **arch)` builds an `ActorCritic`; `policy.load_policy`
turns a shipped name or a checkpoint into a playing `Policy`; `vsearch train` runs
`ppo.train`. Nothing is imported here, so that `vsearch` starts without loading torch.
"""
