"""Output safety: every file pdg_pin writes, atomically, all or nothing.

- :mod:`.writing`: atomic writes, the checks of an output path before computing, the
  claimed ``out`` directory and the all-or-nothing :class:`~.writing.Staging`;
- :mod:`._temporaries`: the names, locks and sweeping of their temporaries.
"""
