"""The simulation layer: robots and their PyBullet world, the feedforward (Eqs. 1-3), the action
path (Eqs. 6-8), the reward terms (Table I) and the gymnasium env that composes them."""
