"""The live closed loop: episodes in the simulator, the evaluator, its report."""
