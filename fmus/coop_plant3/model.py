"""The equations of ``CoopPlant3``: those of fmus/coop_plant/model.py (this folder binds N = 3)."""
from ..coop_plant.model import *  # noqa: F401,F403
