"""Fleet-wide tools: launcher, recorder, MCAP, replay, viewer bridge, experiments, the fleet CLI."""
