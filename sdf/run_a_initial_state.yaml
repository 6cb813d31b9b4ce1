# Initial muscle state of the published run A (revised set, squat posture): an
# isometric equilibrium computed with eta = 66200 but nu = 3 (see docs/model.md section 3).
# Its switch times are [0.111, 0.109, 0.098, 0.101, 0.096, 0.088] s (SOL..HAM).
posture_phi: [2.5277, 0.8295, 2.5385, 0.7504]
stim0: [0.0535, 0.0709, 0.0560, 0.1361, 0.0777, 0.0612]
lce_rel0: [1.32207337, 1.1862846, 1.30889754, 0.94719333, 1.063483, 1.20636607]
gamma0: [7.34753123e-6, 9.72793995e-6, 7.68636471e-6, 1.86903895e-5, 1.06689015e-5, 8.40109849e-6]
