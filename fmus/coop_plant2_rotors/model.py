"""The equations of ``CoopPlant2Rotors``: those of fmus/coop_plant/model.py (this folder binds N = 2 and the rotor-thrust inputs)."""
from ..coop_plant.model import *  # noqa: F401,F403
