"""The equations of ``CoopPlant4``: those of fmus/coop_plant/model.py (this folder binds N = 4)."""
from ..coop_plant.model import *  # noqa: F401,F403
