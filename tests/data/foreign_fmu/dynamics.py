RATE = 7.0  # the foreign dynamics.py
