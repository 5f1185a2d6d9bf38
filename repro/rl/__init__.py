"""The learning layer: PPO as the paper runs it (repro.rl.train), a trained policy and its run
settings (repro.rl.policy), and a policy exported to run with torch alone (repro.rl.export)."""
