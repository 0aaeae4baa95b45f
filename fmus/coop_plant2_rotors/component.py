"""``CoopPlant2Rotors``: the cooperative plant of fmus/coop_plant/ for 2 vehicles, driven by each quad's four rotor thrusts (docs/coop.md, "Rotor thrusts")."""
from ..coop_plant.component import CoopPlant2Rotors  # noqa: F401 (this folder's FMU)
