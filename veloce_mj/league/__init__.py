"""The controller league (``veloce league``): every registered controller tuned by the same
optimizer with the same budget, then evaluated on held-out tasks on the hardware plant and
ranked with ties (docs/league.md).

Modules: :mod:`.tasks` (the task templates, data), :mod:`.entries` (controllers and their
declared variants), :mod:`.tuning` (the equal-terms search, cached), :mod:`.ranking` (the
statistics, the score and the ranking), :mod:`.leaderboard` (league.json, Markdown,
figures), :mod:`.league` (the whole run).
"""
