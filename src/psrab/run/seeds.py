"""The episode seed scheme, shared by training, its Ray workers, demonstrations and validation.

Below :mod:`psrab.run.train` and :mod:`psrab.scale.ray` so that neither imports the other for it.
"""

TRAINING_SEED_STRIDE = 10_000_000
"""Training episode seeds of run seed s start at s * TRAINING_SEED_STRIDE (validation seeds lie above 1e9)."""
DEMONSTRATION_SEED_OFFSET = TRAINING_SEED_STRIDE // 2
"""Scripted demonstrations of run seed s start at seed s * TRAINING_SEED_STRIDE + this offset."""
VALIDATION_SEED = 1_000_000_000
"""Validation episode i uses task seed VALIDATION_SEED + i: never a training seed."""
