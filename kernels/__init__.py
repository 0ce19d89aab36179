"""Warp kernels of warpnet: physics only, one file per concern. Users import ``warpnet``, not this.

types      structs, phase and status constants
threads    tension-only Kelvin-Voigt links
contact    capped-cylinder SDF, penalty + regularised Coulomb friction
target     torque-free rotation (float64 RK4)
thrust     corner thrust gating
closing    winch closing line and pair locks
triggers   per-world phase machine, t_open / t_close planes, recordings
integrate  semi-implicit Euler node update; GPU (graph) and CPU (world-serial) launch shapes
fused      one block per world, state on chip, many steps per launch (the fast GPU path)
prefix     the shared free-flight prefix: swept bounds of its world, attitude advance
"""
