START = -1.0  # the foreign utils.py
