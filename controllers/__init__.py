"""Controller implementations of the thesis, registered by name on import.

Importing this package registers every controller with
:data:`veloce_mj.controller.REGISTRY`; the core never imports it (the CLI does).
"""
