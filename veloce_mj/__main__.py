"""``python -m veloce_mj``: the ``veloce`` program (:mod:`veloce_mj.launcher`)."""

from veloce_mj.launcher import entry

entry()
