# The open constants of the paper's two experiments (Sections 4.1 and 4.2), each over a plausible
# range with where the range comes from; ours (`default`) is the value the experiments fly.
#   gcs sensitivity configs/sensitivity/paper.yaml --out results/sensitivity   (Morris, then Sobol)
#   gcs calibrate configs/sensitivity/paper.yaml --out results/sensitivity     (the closest reading)
# Not factors, and why: the gusts' axes (the paper gives its intensities "along the vehicle frame
# axes"; ours act on the world's: with sigma_u = sigma_v, equal coefficients and the yaw held at 0
# the two differ only by the tilt, a few degrees), the Dryden lengths L_u, L_v, L_w (given), the
# gains of Table 2 (given; their certificate is checked before flying). The circle is eq. (69), given;
# the rose is ours (the paper gives no numbers): its size and rate are factors of the rose alone.
name: paper
experiments: [../experiments/paper_circle.yaml, ../experiments/paper_rose.yaml]
seeds: 1-8
duration: 500
morris: {trajectories: 4, levels: 4, seed: 1}
sobol: {n: 8, factors: 3, seed: 1}
calibrate: {evaluations: 30, factors: 3}    # readings tried; factors calibrated per experiment
factors:
  drag:
    target: wind.drag_coeff
    range: [0.25, 4.0]
    log: true
    default: 1.0
    source: "not in the paper: eq. (1) names Delta, not how a gust makes it; ours 1 N per m/s. A factor 4 either way"
  relative:
    target: wind.relative
    range: [0.0, 1.0]
    default: 0.0
    source: "not in the paper; 0 keeps Delta zero outside the window as its Fig. 3 shows, 1 is a full air-relative drag"
  airspeed:
    target: wind.airspeed
    range: [0.5, 5.0]
    log: true
    default: 1.0
    source: "V of the Dryden filters, not given; the circle flies at 0.75 m/s, the rose at up to 3 m/s, a light wind 5 m/s"
  intensity:
    target: wind.sigma_scale
    range: [0.5, 2.0]
    log: true
    default: 1.0
    source: "sigma 1.06 / 0.7 m/s given (light); MIL-F-8785C at 4 m, W20 15 kt gives x1.4 / x1.1; moderate turbulence doubles light"
  gust_start:
    target: wind.window_start
    range: [155.0, 165.0]
    default: 160.0
    source: "the text places the gusts at 160-200 s (the close-ups of Figs. 4-5); read off a figure, +-5 s"
  offset:
    target: initial.offset_scale
    range: [0.5, 1.5]
    default: 1.0
    source: "p(0) = (2, 3, 0) given, but its offset from the path's start is the attitude step at t = 0 that dominates the attitude ISE; half to one and a half times it"
  ref_bw:
    target: params.REF_BW
    range: [5.0, 50.0]
    log: true
    default: 20.0
    source: "the attitude reference's filter (r, r', r'' of the outer loop's angles) is not given; 5-50 rad/s: below the inner loop's poles to well above them"
  rho:
    target: params.scale
    params: [Z_RHO, PHI_RHO, THE_RHO, PSI_RHO]
    controllers: [DSMC]
    range: [0.5, 2.0]
    log: true
    default: 1.0
    source: "Table 2's rho (30, 40) has no unit; ours acts in normalised units (u per unit of B): read in N or N m it is divided or multiplied by M = 1.6 or J = 1.2"
  ismc_r:
    target: params.scale
    params: [Z_R, PHI_R, THE_R, PSI_R]
    controllers: [ISMC]
    range: [0.02, 2.0]
    log: true
    default: 1.0
    source: "Table 2's R (1, 2) with G = [0.1, 0.1]: the literal (56) switches with rho = (G G^T)^-1 R = 50 R; read as rho = R it is 1/50 of ours (READING); up to twice ours for the unit question of rho"
  ismc_form:
    target: params.ISMC_FORM
    levels: [0, 1]
    controllers: [ISMC]
    default: 0
    source: "eq. (56) is dimensionally loose: 0 its literal reading, 1 the textbook -(G B)^-1 rho sign(s) (READING)"
  asmc_kappa:
    target: params.scale
    params: [Z_AS_KAP1, PHI_AS_KAP1, THE_AS_KAP1, PSI_AS_KAP1]
    controllers: [ASMC]
    range: [0.25, 4.0]
    log: true
    default: 1.0
    source: "the ASMC's adaptation rate kappa1 of eq. (66) is not given (the equation is garbled); ours 20"
  asmc_eps:
    target: params.scale
    params: [Z_AS_EPS1, PHI_AS_EPS1, THE_AS_EPS1, PSI_AS_EPS1]
    controllers: [ASMC]
    range: [0.2, 5.0]
    log: true
    default: 1.0
    source: "the ASMC's band eps1 on |s| is not given; ours 0.05"
  hinf_gain:
    target: params.scale
    params: [PHI_HI_A, PHI_HI_B, THE_HI_A, THE_HI_B, PSI_HI_A, PSI_HI_B]
    controllers: [HINF]
    range: [0.5, 2.0]
    log: true
    default: 1.0
    source: "the H-infinity law's a and b (eq. 67) are not given; ours from the LMI gains (docs/RESULTS.md)"
  rose_size:
    target: trajectory.a
    experiments: [paper_rose]
    range: [2.5, 10.0]
    log: true
    default: 5.0
    source: "the rose is not parameterised by the paper (\"high manoeuvrability and high speed\"); ours a = 5 m: half to twice"
  rose_rate:
    target: trajectory.omega
    experiments: [paper_rose]
    range: [0.15, 0.45]
    log: true
    default: 0.3
    source: "ours 0.3 rad/s (3 m/s, 2.25 m/s^2 at a = 5 m); with rose_size up to 9 m/s and 10 m/s^2 (46 degrees of tilt)"
