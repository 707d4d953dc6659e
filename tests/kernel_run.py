"""A notebook executed in a fresh kernel for a test, started again once when the kernel exits
before it answers (:data:`invpend.exercises.grader.KERNEL_START_FAILED`): a port picked for it
was taken by another process before it bound it, seen under the suite's parallel load."""

from __future__ import annotations

from nbclient import NotebookClient

from invpend.exercises.grader import KERNEL_START_FAILED


def execute(nb, cwd, timeout: float):
    """Execute ``nb`` in place with the working folder ``cwd``; the kernel start is tried twice."""
    for attempt in (1, 2):
        try:
            return NotebookClient(nb, timeout=timeout, kernel_name="python3",
                                  resources={"metadata": {"path": str(cwd)}}).execute()
        except RuntimeError as exc:
            if attempt == 2 or KERNEL_START_FAILED not in str(exc):
                raise
