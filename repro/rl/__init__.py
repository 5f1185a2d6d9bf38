"""The learning layer: PPO as the paper runs it (repro.rl.train) and as Sec. VI.B's online learning
runs it (repro.rl.online), their checkpoints (repro.rl.checkpoint), the one class that uses
stable-baselines3's private members (repro.rl.sb3), a trained policy and its run settings
(repro.rl.policy), and a policy exported to run with torch alone (repro.rl.export)."""
