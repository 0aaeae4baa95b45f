"""``CoopPlant4``: the cooperative plant of fmus/coop_plant/ for 4 vehicles (RotorTM's box by default: docs/coop.md)."""
from ..coop_plant.component import CoopPlant4  # noqa: F401 (this folder's FMU)
