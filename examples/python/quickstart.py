# %% [markdown]
# # nonholonomic from Python: a quick start
#
# A notebook in the percent format (open it in Jupyter with jupytext, in VS
# Code or Spyder as cells, or run it as a script:
# `python examples/python/quickstart.py [OUTPUT_DIR]`).
#
# Install once from the repository root: `pip install ./python` (add
# `"./python[sympy,dask]"` for the SymPy models and the Dask example).

# %%
import os
import sys
import tempfile

import numpy as np

import nonholonomic as nh

out = sys.argv[1] if len(sys.argv) > 1 and not sys.argv[1].startswith("-") else tempfile.mkdtemp()
os.makedirs(out, exist_ok=True)

# %% [markdown]
# ## A plan
# The SRC free-floating space manipulator, task T01 (its default task), by
# the Jacobian pseudoinverse iteration over a Fourier basis.

# %%
m = nh.Model("src-manipulator")
print(m.state_names, m.input_names, m.params)
r = m.plan()
print(r.status, r.iterations, f"{r.endpoint_error:.2e}")
print("final state", r.final_state)
print("coefficients", r.coefficients.shape)  # (inputs, basis functions)
states, controls = r.trajectory(np.linspace(0, r.horizon, 5))
print(states)
r.plot(os.path.join(out, "plan.png"))  # the CLI's `plan --plot` picture
r  # in Jupyter: a summary and the plot

# %% [markdown]
# Any start and goal, other options, another model; `to_dict()` is exactly
# the CLI's `plan --json`.

# %%
r2 = m.plan([0, 1.2, 0], [0.5, 1.0, -0.4], horizon=2.0, harmonics=3, method="damped", refine_energy=True)
print(r2.status, r2.control_energy, sorted(r2.to_dict())[:5])
car = nh.Model("kinematic-car", {"L": 2.0})
print(car.plan().status)

# %% [markdown]
# ## A batch, in parallel
# 1 000 goals around T01's goal, planned in Rust on all cores with the GIL
# released; each row is bit-identical to the single plan.

# %%
rng = np.random.default_rng(0)
goals = np.array(m.default_task["goal"]) + rng.uniform(-0.3, 0.3, size=(1000, 3))
batch = m.plan_many(m.default_task["start"], goals)
print(batch, batch.final_state.shape, batch.coefficients.shape)
print("median error", np.median(batch.endpoint_error))
assert np.array_equal(batch.coefficients[7], m.plan(m.default_task["start"], goals[7]).coefficients)

# %% [markdown]
# ## A model from SymPy
# The unicycle written as SymPy expressions: converted once into the
# model-file language and evaluated in Rust with automatic differentiation.

# %%
import sympy as sp  # noqa: E402

x, y, th, v, w = sp.symbols("x y theta v omega")
G = sp.Matrix([[sp.cos(th), 0], [sp.sin(th), 0], [0, 1]])
uni = nh.Model.from_sympy([x, y, th], [v, w], G, angles=[th], name="my-unicycle")
ru = uni.plan(start=[0, 0, 0], goal=[0, 1, 0])
print(ru.status, ru.endpoint_error)
print(uni.analyze(at=[0, 0, 0]).growth_vector)  # [2, 3]: bracket generating

# %% [markdown]
# ## Analysis, singularities, normal form

# %%
a = m.analyze()
print(a.growth_vector, a.accessible, a.in_E, a.in_S)
grid = m.singularity_grid(coordinate_range=(0, 2 * np.pi, 24), param_range=(-0.5, 0.5, 9))
print(grid.sigma_map.shape, grid.singular_points)
grid.plot(os.path.join(out, "sigma_map.svg"))
print(m.normal_form().residual)

# %% [markdown]
# ## Animation
# %%
m.animate(os.path.join(out, "motion.svg"), frames=12)
print("pictures in", out)
