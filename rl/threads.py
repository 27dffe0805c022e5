"""A fixed PyTorch thread count for a block, so that its results do not depend on the machine.

Results of matrix products (and of the QR factorisation behind an orthogonal initialisation) can
differ in the last bit between thread counts; code whose numbers must repeat exactly (training,
and the studies' rollouts of a policy) runs them at a fixed count.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

import torch

__all__ = ["torch_threads"]


@contextlib.contextmanager
def torch_threads(n: int) -> Iterator[None]:
    """Run a block with `n` PyTorch threads, then restore the caller's count.

    Parameters
    ----------
    n : int
        Threads inside the block (:func:`torch.set_num_threads`).

    Examples
    --------
    >>> import torch
    >>> before = torch.get_num_threads()
    >>> with torch_threads(1):
    ...     torch.get_num_threads()
    1
    >>> torch.get_num_threads() == before
    True
    """
    previous = torch.get_num_threads()
    torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(previous)
