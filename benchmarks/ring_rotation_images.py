"""max|F| of the cell-rotation image of every state of a 6-ring census file, and its row.

    PYTHONPATH=$PWD python benchmarks/ring_rotation_images.py states.h5 [GAMMA_DEG]

(``states.h5`` from ``rodnet discover ring --n 6 --w-over-t 8 --at 60 --out states.h5``.)
"""

import math
import sys

import h5py
import jax
import jax.numpy as jnp
import numpy as np

from rodnet.scenes.ring import ring
from rodnet.scenes.ring_symmetry import rotate_cells


def main(path, gamma_deg=60.0):
    scene = ring(6, 8.0)
    problem = scene.problem
    p = problem.inputs(problem.param_values({"gamma": math.radians(gamma_deg)}))
    F = jax.jit(problem.residual)
    with h5py.File(path, "r") as f:
        names = sorted((k for k in f["branches"] if k.startswith("state-")), key=lambda k: int(k.split("-")[1]))
        for name in names:
            u = f[f"branches/{name}/u"][0]
            own = float(np.max(np.abs(np.asarray(F(jnp.asarray(u), p)))))
            image = np.abs(np.asarray(F(jnp.asarray(rotate_cells(scene, u)), p)))
            row = int(np.argmax(image))
            print(f"{name}: max|F| {own:.2e}, of its rotation image {image[row]:.2e} (row {row} of {image.size})")


if __name__ == "__main__":
    main(sys.argv[1], *(float(x) for x in sys.argv[2:3]))
