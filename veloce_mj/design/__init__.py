"""Design tools: gain tuning, simulation campaigns, workspace maps and the L1-norm condition.

* Gain tuning (``veloce tune``): :mod:`~veloce_mj.design.tuning` runs the search; the
  objective is :mod:`~veloce_mj.design.tuning_cost`, the optimisers
  :mod:`~veloce_mj.design.pso` and :mod:`~veloce_mj.design.cma_search`, the outputs
  :mod:`~veloce_mj.design.tuned_scenario`, :mod:`~veloce_mj.design.tuning_plots`,
  :mod:`~veloce_mj.design.evaluation_log` and :mod:`~veloce_mj.design.checkpoint`.
* Campaigns (``veloce sweep``): :mod:`~veloce_mj.design.sweep` runs them; the spec is
  :mod:`~veloce_mj.design.campaign_spec`, one run :mod:`~veloce_mj.design.campaign_task`,
  the table :mod:`~veloce_mj.design.campaign_csv`, the backends
  :mod:`~veloce_mj.design.campaign_backends`, the summary
  :mod:`~veloce_mj.design.campaign_summary` and :mod:`~veloce_mj.design.campaign_plots`.
* Shared by both: the score of a run (:mod:`~veloce_mj.design.scoring`, J of eq 5.8), the
  task a worker runs (:mod:`~veloce_mj.design.scenario_task`) and the process pool
  (:mod:`~veloce_mj.design.worker_pool`).
* :mod:`~veloce_mj.design.workspace` (``veloce workspace``) and
  :mod:`~veloce_mj.design.l1_norm` (``veloce l1 check``).
"""
