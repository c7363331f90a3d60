"""Small problems shared by the engine tests and their subprocesses."""

import jax.numpy as jnp

import continuation as C


def s_curve():
    """``x^3 - x - lam = 0``: an S-shaped branch with two folds at lam = -+2/(3 sqrt 3)."""
    return C.Problem(lambda u, p: jnp.array([u[0] ** 3 - u[0] - p["lam"]]), 1, {"lam": -2.0},
                     measures={"x": lambda u, p: u[0]}, description={"problem": "s_curve"})


S_CURVE_OPTIONS = dict(params={"lam": -2.0}, bounds=(-2.0, 2.0), ds=0.01, ds_max=0.02, tol=1e-12)
