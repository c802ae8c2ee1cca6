"""The exact expected final score of a cell policy walked over recorded score grids, differentiable in its probabilities.

    from training.rl.expected import expected_final
    value = expected_final(score, detected, probs, steps=10)   # (steps + 1, B, rows, cols); value[10][s, y, x]: from that start

A walk is training.offline.walks.walk's: on a detected cell the policy draws a move (probs[k], k moves to go); a
move off the grid is blocked on that axis; on a cell where the face is lost it undoes the move that brought it
there. From a detected start, a lost face is left at once for the cell it was reached from, so the value of a
detected cell needs no memory of the last move:

    V_0 = score
    V_k(c) = sum_a p_k(a | c) * [ V_{k-1}(n)   if n = c + a (blocked) is detected,
                                   0            if the face is lost at n with no move left (k = 1),
                                   V_{k-2}(c)   otherwise: lost at n, undone back to c ]

With one-hot probabilities this is the final score walk() reports, exactly (tests/training/rl). Undetected
starts need the last move and are not served here.
"""

from __future__ import annotations

import numpy as np
import torch

from labelers.plan import MOVES


def neighbours(rows: int, cols: int) -> tuple[torch.Tensor, torch.Tensor]:
    """(9, rows, 1) and (9, 1, cols) long: the row and column each move reaches from every cell, blocked at the edges."""
    ys = torch.arange(rows)[None, :] + torch.as_tensor(MOVES[:, 1])[:, None]
    xs = torch.arange(cols)[None, :] + torch.as_tensor(MOVES[:, 0])[:, None]
    return ys.clamp(0, rows - 1)[:, :, None], xs.clamp(0, cols - 1)[:, None, :]


def expected_final(score: torch.Tensor, detected: torch.Tensor, probs: torch.Tensor, steps: int) -> torch.Tensor:
    """(steps + 1, B, rows, cols): the expected final score from each detected cell with k moves to go (undetected
    cells: 0 for k >= 1, never read). score (B, rows, cols) float (0 where the face is lost), detected (B, rows, cols)
    bool, probs (steps + 1, B, rows, cols, 9): row k the move distribution with k moves to go (row 0 unused)."""
    rows, cols = score.shape[-2:]
    ny, nx = neighbours(rows, cols)
    seen = detected[:, ny, nx].permute(0, 2, 3, 1)  # (B, rows, cols, 9): whether the face shows after each move
    values = [score]
    for k in range(1, steps + 1):
        after = values[k - 1][:, ny, nx].permute(0, 2, 3, 1)
        if k >= 2:
            after = torch.where(seen, after, values[k - 2][..., None])  # lost there: undone, two moves spent
        else:
            after = torch.where(seen, after, torch.zeros_like(after))
        values.append(torch.where(detected, (probs[k] * after).sum(-1), torch.zeros_like(score)))
    return torch.stack(values)


def one_hot_moves(moves: np.ndarray | torch.Tensor) -> torch.Tensor:
    """(..., 9) float one-hot of move indices into MOVES: a deterministic policy for expected_final."""
    return torch.nn.functional.one_hot(torch.as_tensor(moves, dtype=torch.long), len(MOVES)).to(torch.float64)
