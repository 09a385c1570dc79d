"""Consumers of a run's results: none feeds back into a run.

Holds the one writer of a run's files (:mod:`.run_files`: ``metrics.json``,
``results.npz``, plots, ``run.mcap``), the plots and their worker process (:mod:`.plots`,
:mod:`.plot_worker`), Markdown tables (:mod:`.markdown`), the MCAP log with its Foxglove
layout and live server (:mod:`.mcap`), and renders and the viewer (:mod:`.render`).

May import: the engine and everything below it. Never the tools or the CLI.
"""
