"""The MuJoCo physics harness that validates ICR results (built on :mod:`icr`).

Not built yet: it is the physics-validation issue. This package exists so that the distribution's
layout (``icr`` core, ``sim`` physics) is fixed from the start.
"""

__all__: list[str] = []
