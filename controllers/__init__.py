"""Controller implementations of the thesis, registered by name on import.

Importing this package registers every controller with
:data:`veloce_mj.control.controller.REGISTRY` (the ``veloce_mj.controllers`` entry point points
here); the core never imports it.
"""

from veloce_mj_controllers import (  # noqa: F401
    computed_torque,
    fopid,
    l1_ff,
    mrac_pd,
    pd_ff,
    sliding_mode,
    slotine_li,
    super_twisting,
)
