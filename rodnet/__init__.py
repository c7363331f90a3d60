"""rodnet: the mechanics of elastic strip networks (Kirchhoff rods) in JAX.

Modules, one concept each:

* :mod:`rodnet.params`     -- ``Expr``: a constant or an affine function of one named parameter.
* :mod:`rodnet.material`   -- Timoshenko's torsion factor and the rigidity ratios ``a, b``.
* :mod:`rodnet.rotations`  -- quaternion conventions of the paper, directors, 3-1-2 Euler angles.
* :mod:`rodnet.strip`      -- the 13-state strip ODE (optional natural curvature, gravity).
* :mod:`rodnet.integrate`  -- fixed-step diffrax Runge--Kutta flow maps and their Jacobians.
* :mod:`rodnet.network`    -- nodes, node kinds, strips and the well-posedness count.
* :mod:`rodnet.shooting`   -- the multiple-shooting residual and its structured Jacobian.
* :mod:`rodnet.scenes`     -- builders for the paper's scenes (``bigon``).

Everything is float64; angles are radians inside.
"""

import jax

jax.config.update("jax_enable_x64", True)

__all__ = ["__version__"]
__version__ = "0.1.0"
