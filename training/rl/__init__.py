"""Reinforcement learning on the recorded grids: the grid env (ActiveFaceGrid-v0), the exact expected return of a
policy over a grid, and the RL trainers behind `activeface-rl`."""
