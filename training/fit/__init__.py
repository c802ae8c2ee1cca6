"""Fitting: the indexed-shard data, the training loop, its report figures."""
