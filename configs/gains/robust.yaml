# Constants of the two comparators of Section 4.2 that the paper does not give.
# ASMC (eqs. 63-66), per subsystem, normalised input (v = q u): lambda and k_s are chosen so that
# the linear part -k_s (e' + lambda e) is Table 2's PD (k_s lambda = 11.0762, k_s = 7.9104);
# kappa1, kappa2, eps1 set the adaptation of eq. (66) (eps2 = eps1 / 10).
asmc:
  z:     {lambda: 1.4002, k_s: 7.9104, kappa1: 20.0, kappa2: 1.0, eps1: 0.05}
  theta: {lambda: 1.4002, k_s: 7.9104, kappa1: 20.0, kappa2: 1.0, eps1: 0.05}
  phi:   {lambda: 1.4002, k_s: 7.9104, kappa1: 20.0, kappa2: 1.0, eps1: 0.05}
  psi:   {lambda: 1.4002, k_s: 7.9104, kappa1: 20.0, kappa2: 1.0, eps1: 0.05}
# H-infinity (eqs. 67-68), per angle, torque units: tau = b Y(e) - a e'. Near zero Y = -2 e, so
# a = k2 J and b = k1 J / 2 make it Table 2's PD there (J = 1.2).
hinf:
  theta: {a: 9.49248, b: 6.64572}
  phi:   {a: 9.49248, b: 6.64572}
  psi:   {a: 9.49248, b: 6.64572}
