"""Designs as data: TOML files read by `boomerang_jax.load_design`.

Installed as the package `boomerang_jax.designs`, so the built-in designs are found
from any install (`boomerang_jax.design_path("vassberg_v")`).
"""
