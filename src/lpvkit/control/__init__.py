"""Controllers for reduced LPV models: state feedback synthesized by LMIs over a scheduling box, and baselines.

`lpvkit.control.lmi` synthesizes a state feedback u = K(s) x for a polytopic model ẋ = A(s) x + B(s) u,
s ∈ [-1, 1]^n (a cell's model in one box's coordinates, whose 2^n vertex systems the regions stage
exports), with a common Lyapunov matrix: quadratic stabilization with a guaranteed decay rate, a
guaranteed-cost bound, input bounds on an invariant ellipsoid, and a parameter-dependent gain where the
input matrix does not vary. Every solution is re-checked in NumPy, independently of the solver, before
it is returned as feasible. `lpvkit.control.lqr` holds the LQR baselines. Sign convention throughout:
u = K x (not python-control's u = −K x). `lpvkit.control.guidance` is the GPRV's landing guidance (homing,
energy management, final approach, flare) and `lpvkit.control.landing` the compiled 400 Hz closed loop
that flies it with a controller on the nonlinear model or a reduced one (`lpvkit control-landings`).
"""
