"""What a controller drives: the plant a scenario runs on and the hardware between them.

Holds the one declaration of the plant's settings (:mod:`.settings`: the ``[plant]`` keys,
their defaults, ranges and hardware values), the plant options and the model effects
applied to the MuJoCo model, the payload and the sensors (:mod:`.effects`), the three
plants behind one interface (:mod:`.interface`: multibody, analytical and reduced), the
compiled ODE plants (:mod:`.ode`), and the drive (:mod:`.drive`: encoder quantization,
velocity estimate, delay, actuator lag, saturation).

May import: :mod:`veloce_mj.control`, :mod:`veloce_mj.dynamics`, :mod:`veloce_mj.robot` and
the base modules. Never the engine or above.
"""
