"""``CoopAllocation4``: the cooperative allocation of fmus/coop_allocation/ for 4 vehicles
(RotorTM's box by default: docs/coop.md)."""
from ..coop_allocation.component import CoopAllocation4  # noqa: F401 (this folder's FMU)
