"""Design tools: gain tuning, simulation campaigns, workspace maps and the L1-norm condition.

* Gain tuning (``veloce tune``): :mod:`~veloce_mj.design.tuning.tune` runs the search; the
  objective is :mod:`~veloce_mj.design.tuning.cost`, the optimisers
  :mod:`~veloce_mj.design.tuning.pso` and :mod:`~veloce_mj.design.tuning.cma_search`, the outputs
  :mod:`~veloce_mj.design.tuning.tuned_scenario`, :mod:`~veloce_mj.design.tuning.plots`,
  :mod:`~veloce_mj.design.tuning.evaluation_log` and :mod:`~veloce_mj.design.tuning.checkpoint`.
* Campaigns (``veloce sweep``): :mod:`~veloce_mj.design.campaigns.sweep` runs them; the spec is
  :mod:`~veloce_mj.design.campaigns.spec`, one run :mod:`~veloce_mj.design.campaigns.task`,
  the table :mod:`~veloce_mj.design.campaigns.csv_file`, the backends
  :mod:`~veloce_mj.design.campaigns.backends`, the summary
  :mod:`~veloce_mj.design.campaigns.summary` and :mod:`~veloce_mj.design.campaigns.plots`.
* Shared by both: the score of a run (:mod:`~veloce_mj.design.scoring`, J of eq 5.8), the
  task a worker runs (:mod:`~veloce_mj.design.scenario_task`) and the process pool
  (:mod:`~veloce_mj.design.worker_pool`).
* :mod:`~veloce_mj.design.workspace` (``veloce workspace``) and
  :mod:`~veloce_mj.design.l1_norm` (``veloce l1 check``).
"""
