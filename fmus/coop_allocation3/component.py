"""``CoopAllocation3``: the cooperative allocation of fmus/coop_allocation/ for 3 vehicles (RotorTM's triangular plate by default: docs/coop.md)."""
from ..coop_allocation.component import CoopAllocation3  # noqa: F401 (this folder's FMU)
