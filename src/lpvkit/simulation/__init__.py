"""Descent simulation: scenarios (initial conditions, brake programmes, wind), compiled RK4, envelope checks.

Modules, one job each:
  config      SimulationConfig / ProgrammeConfig / WindConfig (the workflow's ``simulation`` section)
  seeds       seed streams per (seed, split, descent id)
  scenarios   draw_scenario: initial state, programme draws, wind field of one descent
  programme   the guided brake programme, evaluated inside the compiled loop
  brakes      rate-limited brake ramps and their event-log replay (brake_at)
  wind        mean profile, Gauss–Markov turbulence, 1-cosine gusts (wind_at)
  integrate   generic fixed-step rk4(system, x0, dt, steps, u, w) (the step and the binding: lpvkit.rk4)
  descent     simulate_descent: the 400 Hz loop until touchdown
  envelope    operating-region check and per-descent summary
  runner      descent → shard with a progress line; shard → summary
  reference   solve_ivp reference integration of a descent (accuracy and speed comparisons)
"""
