"""Policy trials in minutes: cached crops, exact move values, a small RGB-D net, replay and on-policy iterations."""
