"""The robot: what VELOCE is, independent of any simulation.

Holds the parameters of thesis Table 2.1 and the model's assumptions (:mod:`.params`), the
names of the MJCF's joints, bodies and sites (:mod:`.names`), the closed-form kinematics
(:mod:`.kinematics`, pure numpy), the MuJoCo model with its named indices (:mod:`.model`),
and the MJCF's builder and its check against the parameters (:mod:`.builder`,
:mod:`.check`).

May import: the base modules (:mod:`veloce_mj.errors`, :mod:`veloce_mj.files`,
:mod:`veloce_mj.jit`, :mod:`veloce_mj.resources`: the shipped model file). ``kinematics``
and ``params`` never import MuJoCo or Pinocchio.
"""
