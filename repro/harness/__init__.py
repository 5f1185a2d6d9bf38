"""The harness layer: experiment specs and profiles, run keys and the cache, and the launchers that
train a grid of runs (locally or on Ray) into it."""
