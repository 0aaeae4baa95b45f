"""``CoopPlant3``: the cooperative plant of fmus/coop_plant/ for 3 vehicles (RotorTM's triangular plate by default: docs/coop.md)."""
from ..coop_plant.component import CoopPlant3  # noqa: F401 (this folder's FMU)
