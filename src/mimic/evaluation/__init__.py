"""Evaluation of synthesized motion: :mod:`.metrics` (pure functions over arrays), :mod:`.evaluate`
(``mimic evaluate``: files in, a report dict out), :mod:`.report` (its tables) and :mod:`.plot`
(``mimic plot``, the only module that imports matplotlib)."""
