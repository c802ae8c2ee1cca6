"""HydraNet training on dataset versions, and the closed-loop evaluator."""
