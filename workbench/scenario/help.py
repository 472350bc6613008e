"""The command line's help for every :class:`~workbench.scenario.Scenario` field.

One line of plain text per field. Each says whether its default is the paper's value
(§III) or the workbench's choice, and why; ``tests/test_report.py`` checks that every
field has one and says which.
"""

#: One line of plain text per field, for the command line's ``--help``. Each says whether
#: its default is the paper's value (§III) or the workbench's choice, and why.
FIELD_HELP = {
    "kappa": "diffusivity kappa of the PDE (11), > 0; the paper's value",
    "eta": "reaction rate eta of the PDE (11); the paper's value",
    "length": (
        "length l of the bar, > 0; the workbench's reading, as the paper never "
        "states l, and its positions and zeta_c lie in [0, 1]"
    ),
    "boundary": "boundary conditions: neumann (13) or dirichlet; the paper's (13)",
    "n_modes": "modes in the controller's model; the paper's '15 eigenfunctions'",
    "dt": (
        "sample time h of the MPC and of DMOC; the paper's DMOC step, used for the MPC "
        "too, which the paper solves 'at each time instance of the arm movement'"
    ),
    "horizon": "MPC horizon N, >= 1; the paper's value",
    "Q": "MPC weight on the squared L2 norm of the profile, >= 0; the paper's value",
    "R": "MPC weight on u^2, > 0; the paper's value",
    "u_bounds": "hard input bounds (29c): low,high; the paper's value",
    "x_bounds": (
        "point-state bounds (29d)-(29e) at the constraint point: low,high; the paper's value"
    ),
    "constraint_point": (
        "zeta_c of the point-state constraint, in [0, l]; the paper's value "
        "r_w = delta(zeta - 0.41)"
    ),
    "slack_weight": (
        "weight rho of the linear slack penalty, > 0 (inf: a hard constraint); the workbench's "
        "choice, a term the paper does not have: above the largest multiplier "
        "of the hard constraint it makes the penalty exact, so the slack is zero whenever "
        "the constraint can be met"
    ),
    "slack_quadratic_weight": (
        "weight sigma of the quadratic slack penalty, the paper's eps^T Q eps of (26), >= 0; the "
        "workbench's choice (the paper gives no value): small, since a large "
        "one makes the QP stiff in eps"
    ),
    "du_weight": (
        "weight P on the input change in (25), >= 0; off (0) by the workbench's choice: "
        "the paper gives no value"
    ),
    "du_max": (
        "limit on |u_i - u_(i-1)| in (26), inf for none; off (inf) by the "
        "workbench's choice: the paper gives no value"
    ),
    "cost_modes": (
        "all: Q weighs every modal coordinate, the whole L2 norm of the profile (Parseval); "
        "slow: only the slow modes, as in the paper's (28). The workbench's "
        "choice is all, since (25) weighs the profile's norm"
    ),
    "positions": (
        "prespecified actuator positions, distinct, in [0, l]: p1,p2,...; the paper's "
        "five, read from its garbled 'p_j = [0 1 0.3 0.5 0.7 0.9]'"
    ),
    "start_position": ("where the arm starts, one of the positions; the paper's value p_1 = 0.1"),
    "initial_profile": ("shape of x(zeta, 0): sine, cosine or gaussian; the paper's sin(pi zeta)"),
    "initial_amplitude": "amplitude a of the initial profile; the paper's sin(pi zeta)",
    "initial_wavenumber": (
        "wavenumber k of a sine/cosine initial profile (k pi zeta / l), > 0; the "
        "paper's sin(pi zeta)"
    ),
    "initial_center": (
        "centre of a gaussian initial profile, in [0, l]; the workbench's (the paper's "
        "profile is a sine)"
    ),
    "arm_mass": (
        "arm inertia M, > 0; the workbench's choice: section III gives no arm, "
        "so Fig. 2's scaled arm with L = 10 (M = 10 L^2)"
    ),
    "arm_damping": "arm damping C, >= 0; the workbench's choice, Fig. 2's arm (C = 1e-3 L)",
    "arm_stiffness": "arm spring constant K, >= 0; the workbench's choice, Fig. 2's arm (K = 2 L)",
    "dmoc_steps": "steps N_d of a DMOC transfer, >= 2; the paper's value",
    "alpha": (
        "DMOC quadrature point alpha, in [0, 1]; the workbench's choice (the "
        "paper lists 0, 1/2 and 1): the midpoint rule, second order and energy-conserving"
    ),
    "transfer_weight": (
        "weight w of J_dmoc in the decision (30), >= 0; the workbench's choice: "
        "(30) adds the two costs unweighted, but they have different units; with 1e-5 a "
        "neighbour move costs 37.5 against a best MPC cost of about 780 at the first decision"
    ),
    "decision_interval": (
        "samples between decisions while the arm is at rest, >= 1; the workbench's "
        "reading of the paper's algorithm: decide whenever the arm is at rest"
    ),
    "mpc_formulation": (
        "condensed (states eliminated, solved directly) or sparse (the problem as printed); "
        "the workbench's choice is condensed, for speed: both give the same plan"
    ),
    "mpc_solver": (
        "QP solver of the closed-loop MPC, e.g. DAQP or CLARABEL; the workbench's "
        "choice (the paper names none): a fast active-set solver for the "
        "small dense condensed QP"
    ),
    "plant": (
        "high-fidelity plant: finite_element or modal; the workbench's "
        "choice is finite_element, since the paper's 15-mode model needs an independent "
        "truth to act on"
    ),
    "plant_resolution": (
        "nodes of the finite-element plant, or modes of the modal plant; the workbench's "
        "choice of 401 nodes: its error is far below the 15-mode model's (notebook 02)"
    ),
    "sensors": (
        "point sensor positions for output feedback, distinct, in [0, l]: s1,s2,...; the "
        "paper's choice is none (empty): it feeds back the full modal state"
    ),
    "measurement_noise": (
        "standard deviation sigma_v of each sensor reading, >= 0; the workbench's choice "
        "(the paper has no sensors): used only with sensors"
    ),
    "process_noise": (
        "standard deviation sigma_w of the modal process noise the Kalman filter assumes "
        "per sample, >= 0 (the plant itself is not disturbed); the workbench's choice: "
        "a tuning knob, small since the model is exact for its own modes"
    ),
    "noise_seed": (
        "seed of the measurement noise, >= 0 (same seed, same run); the workbench's choice"
    ),
    "initial_estimate": (
        "the filter's initial estimate: zero, or exact (the plant's true modal state); the "
        "workbench's choice is zero: nothing is known before the first reading"
    ),
    "backoff": (
        "k of the back-off k*sigma at zeta_c: the point bounds are tightened by k times the "
        "filter's standard deviation there, >= 0; the workbench's choice is 0 (off)"
    ),
}
