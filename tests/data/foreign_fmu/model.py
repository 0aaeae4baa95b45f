MARK = 42.0  # the foreign model.py
