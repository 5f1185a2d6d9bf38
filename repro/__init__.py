"""repro: a PyBullet reproduction of instruction learning (Ye et al.).

Data flows one way: experiment spec -> run configs -> PPO runs cached in results/ -> figures.
"""

__version__ = "0.1.0"
