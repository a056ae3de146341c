"""The one tolerance table of the test suite: ``TOL``, name -> value.

Every tolerance of the tests is an entry here, and each entry says why it has
the value it has (a tolerance local to one check, whose value is evident from
the check, is a literal with a comment beside it instead).  Tests import it as
``from tolerances import TOL``, as they import ``qp_helpers``: pytest puts
``tests/`` on ``sys.path`` for the test modules (rootdir-relative, no
``__init__.py``), so this is a plain module, imported once.  Not from
``conftest``: pytest imports that itself, and a test that imports it again
(``tests.conftest``) runs it twice.  ``tests/test_tolerances.py`` checks that
the table is well-formed and that no test module keeps a table of its own.
"""

from __future__ import annotations

#: Tolerances, name -> value (a float, a (low, high) band, or per-vehicle values).
TOL = {
    # Eq. (48) is printed with 4 decimals; the code must match to half a unit
    # in the last printed place, well inside the 1e-3 the reproduction asks for.
    "eq48_abs": 0.5e-4 + 1e-9,
    # Two exact algorithms on the same (well-conditioned) problem: LQT
    # recursion vs condensed QP.  Round-off at horizon <= 40 stays ~1e-12.
    "lqt_vs_qp_rel": 1e-9,
    # DARE-terminated finite-horizon MPC equals LQR: round-off only.
    "mpc_lqr_rel": 1e-9,
    # Finite differences on polynomials they are exact for: round-off only,
    # scaled by the data (values up to ~1e3, h = 0.1, third derivative /h^3).
    "fdm_exact_rel": 1e-8,
    # Jacobians from CasADi automatic differentiation: exact up to round-off.
    "jacobian_abs": 1e-12,
    # Quadrotor EOM, mixer and eq. (43) transforms against closed forms: a
    # handful of flops on numbers <= ~1e3 (mixer condition number <= ~1e2), so
    # round-off stays below ~1e-13 relative; any wrong sign or missing term of
    # the EOM shows at >= 1e-6.
    "closed_form_rel": 1e-12,
    # The same EOM expressions evaluated by two engines (NumPy vs CasADi SX, or
    # a batch vs single calls): only libm sin/cos paths and operation order
    # differ, a few ulp.
    "backend_rel": 1e-12,
    # Complex-step derivative (step 1e-30, no subtraction) vs CasADi AD: both
    # exact up to round-off.
    "complex_step_rel": 1e-12,
    # Central differences with h = 1e-6 on O(1) states: truncation
    # h^2 |f'''| / 6 ~ 1e-12 plus round-off eps |f| / h ~ 1e-10 |f|.
    "central_diff_rel": 1e-7,
    # Formation slots and references: a rotation by sin/cos plus a few additions
    # of positions <= ~1e3 m, so round-off is ~1e-13 m; 1e-10 m is still far below
    # anything physical (a sign or axis swap shows at >= 1e-1 m).
    "geometry_abs": 1e-10,
    # Yaw PI closed loop after 30 s (300 steps): the slowest discrete pole has
    # |z| = 0.886, so a transient decays by 0.886**300 ~ 1e-16; the 1e-9 rad
    # (and rad/s) margin covers eigenvector conditioning and round-off.
    "yaw_settled_abs": 1e-9,
    # O(1) yaw quantities computed two ways: 4x4 eigenvalues vs roots of the
    # degree-5 closed-loop polynomial (observed 5e-13), controller steps vs the
    # closed-loop matrix (~1e-15), wrapped angles.  A 1 % gain error moves the
    # poles by ~1e-2, so 1e-10 still catches any wrong gain or sign.
    "yaw_roundoff_abs": 1e-10,
    # Error ratio of the fourth-order stencils of eq. (40) when h halves
    # (0.1 -> 0.05 s, sin on [0, 2]): 2**4 = 16 asymptotically, measured
    # 15.98; the band admits the next Taylor term but excludes order 3 (8) or 5 (32).
    "fdm_order4_ratio": (14.0, 18.0),
    # Consensus flight path (precomputed linear maps) vs a step-by-step loop
    # of eq. (15), horizon <= 40: matrix powers with |eig| < 1 and gains <= 60,
    # round-off measured ~1e-15 relative to the largest path entry.
    "consensus_loop_rel": 1e-12,
    # Scalar DARE vs its quadratic-formula root: a well-conditioned scalar
    # problem, so the Schur-based solver is accurate to a few ulp.
    "dare_closed_form_rel": 1e-12,
    # Riccati residual relative to the sum of the norms of its four terms, on
    # random stabilisable problems (n <= 6, ||A|| <= ~3): backward-stable
    # solver, measured <= 1.3e-13 over 400 draws; 1e-10 leaves room for
    # ill-conditioned draws.
    "dare_residual_rel": 1e-10,
    # J(u* + d) - J(u*) = d'Hd/2 at the minimiser, relative to J + d'Hd/2:
    # sums of N (n + m) rounded products, measured <= 6e-16; a wrong gradient
    # term shows at the size of the perturbation (>= 1e-3).
    "cost_identity_rel": 1e-12,
    # H u* + F' xbar = 0 relative to ||H|| ||u*|| + ||F' xbar||: a backward-
    # stable Cholesky solve (cond(H) <= ~3e2 on the paper problems), measured
    # <= 3e-16.
    "stationarity_rel": 1e-12,
    # Predicted states of eq. (23) vs the step x+ = A x + B u, N <= 30:
    # products of well-scaled matrices, measured <= 9e-16 of the largest state.
    "prediction_rel": 1e-12,
    # --- QP backends (tests/test_solvers*.py, test_constrained_mpc.py) -------
    # Every backend's z within 1e-6 of the exact one, relative to
    # max(||z||, 1), with the solver tolerances below: what every backend
    # reaches when tightened, and enough for the MPC's first control (a plan
    # error of ~1e-6 stays ~1e-6 in the stable closed loop, see
    # closed_loop_backend_rel).
    "qp_backend_rel": 1e-6,
    # Every hard constraint satisfied to 1e-5 (absolute): what the MPC's own
    # acceptance check allows (CondensedMPC's verify_tol, default 1e-5 times
    # max(1, |bound|)), so a solution held to it is never refused there.
    "qp_feasibility_abs": 1e-5,
    # Objective at the backend's z vs the exact optimum, relative to
    # max(|f*|, 1): first-order in the z error, second-order at an interior
    # optimum, so it is no looser than the z check.
    "qp_objective_rel": 1e-6,
    # KKT residuals (stationarity, primal, complementarity; the relative
    # measures of solvers.kkt.KKTResiduals) of a backend's (z, y, y_box), and
    # its multipliers against known ones, relative to max(||y||, 1): the
    # multipliers are as accurate as z, so the same 1e-6; a wrong sign or a
    # wrong active set shows at O(1).
    "qp_kkt_rel": 1e-6,
    # KKT residuals of the reference (quadprog, an exact active-set method on
    # problems with cond(H) <= ~50 and n <= 40): round-off only.
    "qp_reference_kkt": 1e-9,
    # The largest constraint violation of one z computed twice, by the
    # backends' shared check and by QP.primal_residual: the same subtractions,
    # only the product A z may sum in another order (entries O(1-10), n <= 12),
    # so a few ulp of 10; a wrong row or sign shows at >= 1e-3.
    "residual_two_ways_abs": 1e-12,
    # --- solver tolerances of those tests (tests/qp_helpers.py, TIGHT) -------
    # OSQP's eps_abs = eps_rel (osqp, qpsolvers:osqp).  OSQP stops on its
    # residuals, so z is off by up to ~cond(H) eps.  Polishing makes z exact
    # on the detected active set, but with no active set (unconstrained
    # problems, inactive MPC constraints) nothing is polished and z is only
    # eps-accurate: at the backend's default 1e-6 the MPC's first control was
    # 2e-6 off.  1e-10 leaves four orders of magnitude for cond(H) under
    # qp_backend_rel (cond(H) = 273 for the paper's follower).
    "osqp_eps": 1e-10,
    # Clarabel's tol_gap_abs, tol_gap_rel and tol_feas (qpsolvers:clarabel):
    # an interior-point method's z error near a degenerate active set is
    # larger than its gap and residuals; 1e-10 (the solver's default is 1e-8)
    # keeps z within qp_backend_rel on every problem of the tests.
    "clarabel_tol": 1e-10,
    # The one tolerance of the casadi:* backends (their "tol" setting, mapped
    # onto each plugin's names in solvers/casadi_plugins.py), for the plugins
    # whose defaults are looser: qpOASES' terminationTolerance (qpOASES'
    # default 5e6 eps = 1.1e-9), HiGHS' feasibility tolerances (1e-7), DAQP's
    # primal_tol (1e-6).  At 1e-9 the residuals they bound are four orders
    # below qp_feasibility_abs, and z is within qp_backend_rel for the
    # conditioning of the tests' problems; plugins with tighter defaults
    # (piqp, proxqp, IPOPT) keep theirs.
    "casadi_tol": 1e-9,
    # --- plant (tests/test_plant.py) ----------------------------------------
    # RK4 on motions whose exact solution is a polynomial of degree <= 2 in t
    # (free fall, a constant moment about one axis): exact up to round-off,
    # accumulated over <= 300 substeps on values <= ~3e2, measured 1.3e-15
    # relative; a wrong RK4 weight shows at >= 1e-4.
    "rk4_exact_rel": 1e-12,
    # Error ratio of RK4 when the step halves (1 s period, 5 -> 40 substeps,
    # a tumbling vehicle): 2**4 = 16 asymptotically, measured 15.6-15.9; the
    # band excludes order 3 (8) and order 5 (32).
    "rk4_order4_ratio": (14.0, 18.0),
    # --- constrained MPC (tests/test_transcription.py, test_constrained_mpc.py)
    # A transcription's objective and rows vs the cost of eq. (17) and E x_k,
    # u_k - u_{k-1} from a step-by-step simulation, relative to the size of
    # the terms: sums of O(N n) products of O(1) numbers (||A|| <= 1.2,
    # N <= 6), so round-off only (measured <= 1.3e-15); a wrong or missing
    # term shows at O(1).
    "transcription_rel": 1e-12,
    # Condensed vs sparse formulation, both solved by an exact active-set
    # method (DAQP): two different QPs with the same minimiser, each solved to
    # round-off times its conditioning (measured <= 3.2e-13 on the paper's
    # follower and 60 random problems); a wrong transcription shows at >= 1e-3.
    "formulation_rel": 1e-9,
    # Eq. (29) two ways: the precomputed Cholesky gain -H^-1 F' vs a dense
    # solve, relative to max |u|; cond(H) = 273 for the follower, so the
    # difference is ~cond * eps (measured 6e-15).
    "gain_vs_solve_rel": 1e-12,
    # --- run metrics (tests/test_metrics.py) ---------------------------------
    # A statistic of logged samples (median, percentile, max, a degree
    # conversion, a difference quotient) against the same statistic computed
    # independently (Python's statistics / math modules): a few rounded
    # operations on <= 1e4 samples of O(1-1e2), so ~1e-15 relative; 1e-12 still
    # catches a wrong percentile rule or unit (errors >= 1e-2).
    "summary_stat_rel": 1e-12,
    # --- scenario files (tests/test_scenario.py) ------------------------------
    # Waypoint coordinates written with 4 decimals: each is off by <= 5e-5 m,
    # so a distance to a fitted centre by <= 5e-5 * sqrt(2) ~ 7.1e-5 m (plus
    # round-off of the fit, ~1e-13 m).  A misplaced circle waypoint shows at
    # >= 1e-2 m.
    "toml_coordinate_abs": 1e-4,
    # Time on the comprehensive loop (WP15 -> WP32 at its cruise speed) vs the
    # paper's 60 m / 0.45 m/s climb: within 1 s the leader closes the loop
    # within 0.45 m of 60 m, inside the +-0.5 m required on the climb target.
    "circle_climb_sync_s": 1.0,
    # --- closed loop (tests/test_runner.py) -----------------------------------
    # Straight scenario, followers starting 3.6 m off their slots: the error at
    # the last step [m].  The converged closed loop leaves ~1 cm (the leader
    # has stopped); 0.2 m is a tenth of the 5 m slot spacing, far below a
    # follower that never converged (>= 3 m).
    "straight_converged_abs": 0.2,
    # ... and the largest error over the last 5 s (the leader braking onto the
    # end point) as a fraction of the initial one: measured 0.03; a loop that
    # only halves the error, or regrows it, fails.
    "straight_decay_ratio": 0.1,
    # The same closed loop with OSQP instead of the closed form, no
    # constraints: each control channel's largest difference relative to its
    # largest value.  OSQP stops at eps_abs = eps_rel = 1e-6 (solvers/osqp_.py)
    # so each plan is off by ~1e-6 and the stable closed loop does not
    # amplify it (measured 1.6e-6 over the 30 s run); a different QP (a wrong
    # weight or reference) shows at >= 1e-2.
    "closed_loop_backend_rel": 1e-5,
    # --- RotorPy plant (tests/test_rotorpy.py) --------------------------------
    # Frame and quaternion round trips: a few rotations and sums of O(1)
    # numbers (positions <= 1e3 m), so round-off ~1e-12; a swapped axis or a
    # missing sign shows at O(1).
    "frames_roundtrip_abs": 1e-9,
    # RotorPy (aero off, rtol 1e-7) against our plant with the same
    # parameters and a thrust lag of RotorPy's tau_m, attitude doublets and a
    # yaw step [rad, m]: both are linear in the differential rotor thrust to
    # first order, measured <= 1e-7; with the lag unmatched the difference is
    # 1e-3 rad (Hummingbird), a wrong sign or axis the size of the excursion.
    "rotorpy_attitude_abs": 1e-5,
    # ... a 10 % collective-thrust doublet: RotorPy lags the rotor *speed*,
    # thrust k omega^2 lags like ours only to first order; the second-order
    # difference is a fraction of the speed change (4.9 %), measured 0.5 % of
    # the altitude excursion (Hummingbird) and 2.7 % (Crazyflie, tau_m 72 ms);
    # unmatched lag gives 12 % and 160 %.
    "rotorpy_thrust_rel": {"hummingbird": 0.01, "crazyflie": 0.04},
    # Hover with RotorPy's aerodynamics on, calm air, 2 s: every aero term is
    # zero at zero airspeed and zero body rates; integration noise only.
    "rotorpy_hover_abs": 1e-9,
    # --- solver comparison (tests/test_compare.py) ----------------------------
    # A QP backend's first control against the closed form of eq. (29) at the
    # same state and reference, on steps where no constraint is active, relative
    # to the largest closed-form control: then both are the unconstrained
    # minimiser, so DAQP (exact active set) agrees to round-off times cond(H)
    # ~3e2 (measured 1.1e-13); a wrong reference or gain shows at O(1).
    "shadow_inactive_rel": 1e-9,
    # The comparison's requirement: a constrained backend holds the 25 deg limit on the
    # nonlinear plant within 0.5 deg (the linearisation of the tilt bound).
    "tilt_linearisation_deg": 0.5,
    # --- the follower law (tests/test_follower_law.py) -------------------------
    # One block on k stacked rows against the same block row by row: the same
    # operations on the same numbers, the products as one gemm instead of k gemv
    # (a different summation order), so a few ulp of the rows' largest entry;
    # a row given another row's data or age shows at O(1).
    "stacked_rows_rel": 1e-13,
    # The batched fleet against the one-vehicle oracle, given the same inputs at
    # every step: the same operations on the same numbers, only grouped into
    # stacked products (gemm where the oracle's are gemv, one FDM product per
    # message for its rows), so round-off: a few ulp of the largest entry
    # (positions <= 1e3 m), relative to the step's largest number (its flight
    # path's positions: every product of the step rounds at their size).
    # Measured <= 1.1e-13 on the short turn with every fault; a wrong row, gather,
    # age or sign shows at >= 1e-6.
    "follower_oracle_rel": 1e-12,
    # --- round-off: one quantity two ways (any module) -----------------------------
    # Two computations of an O(1)-O(1e2) quantity by a handful of flops (a
    # rotation and its inverse, a unit vector, a sum of closed forms, a product of
    # a few small matrices, a batch against single calls, one engine against
    # another): they differ by a few ulp of the largest, measured <= 2e-13 at every
    # use; 1e-12 leaves room for other draws, and a wrong sign, axis, factor or
    # term shows at >= 1e-3.
    "roundoff_abs": 1e-12,
    # ... the same, relative to the values compared (measured <= 5e-14).
    "roundoff_rel": 1e-12,
    # One computation done twice, or the same operations rearranged: a matrix
    # exponential of the same block by two callers of one algorithm, prediction
    # matrices against matrix powers, a Cholesky factor multiplied back, a
    # closed-form solution that is exact (an unconstrained or clipped box QP), a
    # lookup against its vectorised form.  Measured <= 4e-16 at every use: 1e-14
    # is ~50 ulp of O(1) numbers.
    "repeat_abs": 1e-14,
    # ... the same, relative to the values compared (or to the largest of them).
    "repeat_rel": 1e-14,
    # The same arithmetic element by element or broadcast, a closed form that
    # floating point meets exactly (atan2 on an axis, 1 - cos at the ends and the
    # middle of a gust), or the absolute floor under a relative check where the
    # value expected is 0 (a zero coefficient, a zero matrix entry): an ulp or
    # two of numbers below 4 (ulp(4) = 8.9e-16), measured <= 1.1e-16 wherever
    # this is the bound that applies.
    "ulp_abs": 1e-15,
    # --- limits, sample times ---------------------------------------------------------
    # A quantity the code limits (a turn rate or acceleration, a speed, a
    # rotor thrust, a formation spacing, an arc-length step), recomputed by the
    # test and compared with its limit: at the limit it equals it up to the
    # round-off of the recomputation (a difference quotient, a norm, a sum of a
    # few terms), a few ulp; 1e-9, relative and absolute, admits that and
    # nothing that a wrong limit would give (>= 1e-3 relative).
    "limit_slack": 1e-9,
    # Sample times k dt (dt = 0.1 s, k <= 1e4) are off the decimal grid by
    # round-off, up to ~1e-12 s: a time compared with a multiple of the period
    # gets 1e-9 s of slack, a ten-millionth of a step, so that the sample meant
    # falls on the side meant.
    "time_grid_abs": 1e-9,
    # --- statistics of random draws ---------------------------------------------------
    # Sample standard deviation of 24 000 independent normal sensor-noise draws
    # against the sigma asked for: its relative standard error is 1 / sqrt(2 N) =
    # 0.46 %, so 3 % is a 6.5-sigma bound (measured 0.7 % and 1.0 %) that still
    # catches a unit slip (deg for rad) or a variance given as a sigma.
    "noise_std_rel": 0.03,
    # --- finite differences (tests/test_fdm.py) ------------------------------------
    # Error ratio of the boundary stencils when h halves (0.1 -> 0.05 s, sin on
    # [0, 2]): 2**p for a stencil of order p, so 8, 4, 2 for (d1, d2, d3) of the
    # cubic boundary and 2, 1, 0.5 of the linear one; measured within 2.1 %.
    # 10 % admits the next Taylor term and excludes the neighbouring orders (a
    # factor of 2).
    "fdm_boundary_ratio_rel": 0.1,
    # --- plant with a mismatched vehicle (tests/test_disturbances.py) -----------------
    # RK4 at h = 0.01 s: a smooth closed form (constant acceleration, an
    # exponential approach with a time constant >= 0.1 s) over one control period
    # is met to round-off (measured 1.4e-13 relative).
    "rk4_smooth_rel": 1e-10,
    # ... the first-order motor lag (tau = 0.03 s, h / tau = 1/3) has a local RK4
    # error of (h / tau)^5 / 120 ~ 3e-5 per step (measured 1.9e-6 relative).
    "rk4_motor_lag_rel": 2e-4,
    # --- wind and Dryden turbulence (tests/test_wind.py) ------------------------------
    # Dryden parameters (MIL-F-8785C) in SI against the same formulas in feet:
    # a handful of flops and the 0.3048 conversion, round-off only.
    "dryden_closed_form_rel": 1e-12,
    # Stationary variance of the exactly discretised filter vs sigma^2: Van
    # Loan's expm and the Lyapunov solve each cost a few ulp times the
    # condition number (dt/tau down to ~1e-4 here), far below 1e-9.
    "dryden_stationary_rel": 1e-9,
    # Sample standard deviation over 200k steps = 12 500 correlation times of
    # u: its relative standard error is ~sqrt(tau / (2 T)) = 0.6 %, so 3 %
    # is a 5-sigma bound that still catches a factor sqrt(2) or sqrt(pi) slip.
    "dryden_sample_std_rel": 0.03,
    # Sample mean of the same series, in sigmas: its standard error is
    # sqrt(2 tau / T) = 1.3 % of sigma, so 5 % is a 4-sigma bound (measured
    # 1.2 %); a mean wind leaking into the turbulence shows at its own size.
    "dryden_sample_mean_sigma": 0.05,
    # Sample autocorrelation at one correlation time: standard error ~0.01;
    # the first- and second-order forms differ there by 0.18.
    "dryden_autocorr_abs": 0.05,
}
