"""Fast control tick: compiled QP (11) assembly + RNN update, single arm and batched."""

from rnnctl.fast.controller import BatchedFastController, FastController, FastRun, simulate_fast

__all__ = ["BatchedFastController", "FastController", "FastRun", "simulate_fast"]
