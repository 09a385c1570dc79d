"""Identification of VELOCE's dynamics from a run's log, and the identified model.

One concept per module:

* :mod:`~veloce_mj.identification.excitation`: the excitation trajectory (point-to-point
  moves optimized for the condition number; ``veloce design excitation``);
* :mod:`~veloce_mj.dynamics.regressor`: the closed-chain regressor
  Gamma = Phi^T Y(q, v, v_dot) theta;
* :mod:`~veloce_mj.identification.base_parameters`: base parameters by pivoted QR (rank
  tolerance stated there);
* :mod:`~veloce_mj.identification.filtering`: the zero-phase filter and differentiation;
* :mod:`~veloce_mj.dynamics.friction`: viscous, Coulomb and passive-damping columns;
* :mod:`~veloce_mj.identification.least_squares`: weighted least squares with standard
  deviations, and the excitation check;
* :mod:`~veloce_mj.identification.identify`: the identification on arrays
  (:class:`Identifier`);
* :mod:`~veloce_mj.identification.adequacy`: whether the model explains its log (the noise
  estimate, the rule, the warnings) and the standard deviations with model error;
* :mod:`~veloce_mj.identification.log_input`, :mod:`~veloce_mj.identification.truth`,
  :mod:`~veloce_mj.identification.report`, :mod:`~veloce_mj.identification.log_identification`:
  reading a log, the plant's true values, the report, the whole ``veloce identify``;
* :mod:`~veloce_mj.dynamics.identified_parameters`: the parameters file;
* :mod:`~veloce_mj.dynamics.identified`: the identified model as a
  :class:`~veloce_mj.dynamics.base.Dynamics` (``feedforward_model = "identified"``).

Method, tolerances and measured accuracy: ``docs/identification.md``.
"""

from __future__ import annotations

from veloce_mj.dynamics.friction import parse_kinds
from veloce_mj.dynamics.identified import IdentifiedDynamics
from veloce_mj.identification.filtering import SignalOptions
from veloce_mj.identification.identify import IdentificationOptions, Identifier
from veloce_mj.identification.log_identification import identify_log

__all__ = [
    "IdentificationOptions",
    "IdentifiedDynamics",
    "Identifier",
    "SignalOptions",
    "identify_log",
    "parse_kinds",
]
