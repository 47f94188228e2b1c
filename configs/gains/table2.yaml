# Table 2 of the paper. k1, k2 of z and the angles are for the normalised double integrator
# (B = [0, 1]); gcs checks them against Proposition 2 at the experiment's alpha and eps.
k:
  z: [11.0762, 7.9104]
  theta: [11.0762, 7.9104]
  phi: [11.0762, 7.9104]
  psi: [11.0762, 7.9104]
  x: [2.0, 2.4]          # outer loop (not from the LMI, Section 4.1)
  y: [2.0, 5.0]
rho: {z: 30.0, theta: 40.0, phi: 40.0, psi: 40.0}     # DSMC
R: {z: 2.0, theta: 1.0, phi: 1.0, psi: 2.0}           # ISMC
G: {z: [0.1, 0.1], theta: [0.1, 0.1], phi: [0.1, 0.1], psi: [0.1, 0.1]}
