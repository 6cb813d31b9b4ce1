# drake_jump parameter set 'original' (docs/model.md section 2). SI units.
# Muscle order everywhere: SOL, GAS, VAS, RF, GLU, HAM.
name: original
description: >
  Original parameter set of van Soest & Bobbert (1993): original segment lengths, eta 52700, nu 3, r_PE 1.4.
skeleton: package://drake_jump/jumper_original.sdf
default_posture: squat
postures:
  # absolute segment angles phi1..phi4 (foot, shank, thigh, HAT), rad, CCW from +x
  squat: [2.5277, 0.8295, 2.5385, 0.7504]
  original: [2.28376, 0.83685, 2.59113, 0.731983]
  # upright standing, the foot flat on the floor (phi1 = heel_contact.foot_flat_angle):
  # ankle 107, knee 170, hip 174 deg anatomical; the CM 0.06 m in front of the ankle.
  # Our choice, for countermovement jumps; it needs the heel contact to be in balance.
  standing: [2.7035, 1.4312, 1.6057, 1.5010]
heel_contact:
  # Optional unilateral heel-floor contact; off in the reference model (docs/model.md 1).
  # Heel location and contact law: see drake_jump.model.params.HeelContactParameters.
  enabled: false
  foot_flat_angle: 2.7035       # rad, phi1 with the foot flat: pi - asin(0.070 / 0.165)
  toe_to_heel_distance: 0.20    # m, heel behind the toe along the floor (Winter 2009)
  stiffness: 1.0e+6             # N/m, Hunt-Crossley penetration stiffness (our choice)
  dissipation: 20.0             # s/m, Hunt-Crossley dissipation (our choice)
contractile:
  hill_a_rel: 0.41
  hill_b_rel: 5.2
  eccentric_slope_factor: 2.0
  eccentric_force_asymptote: 1.5
  eccentric_linear_slope: 200.0
  min_isometric_force: 1.0e-5
  full_speed_active_state: 0.3
  pe_rest_length_rel: 1.4
activation:
  rate_constant: 11.25
  max_calcium: 1.373e-4
  calcium_sensitivity: 52700
  hill_exponent: 3
  length_sensitivity_k: 2.9
  min_active_state: 0.005
muscles:
  # mtc_length: l_OI = sum over joints of a0 + a1*x + a2*x^2 (x = geometry angle, rad)
  SOL:
    max_isometric_force: 8000.0
    optimal_ce_length: 0.055
    tendon_slack_length: 0.235597
    force_length_width: 0.56
    tendon_strain_at_max_force: 0.04
    mtc_length: {ankle: [0.22958272, -0.062719541, -0.0081202], knee: [0, 0, 0], hip: [0, 0, 0]}
  GAS:
    max_isometric_force: 4000.0
    optimal_ce_length: 0.055
    tendon_slack_length: 0.376083
    force_length_width: 0.56
    tendon_strain_at_max_force: 0.04
    mtc_length: {ankle: [0.35059272, -0.062719541, -0.0081202], knee: [0.043828152, -0.018551168, 0.0014643], hip: [0, 0, 0]}
  VAS:
    max_isometric_force: 9000.0
    optimal_ce_length: 0.093
    tendon_slack_length: 0.160
    force_length_width: 0.56
    tendon_strain_at_max_force: 0.04
    mtc_length: {ankle: [0, 0, 0], knee: [0.21305311, 0.042, 0], hip: [0, 0, 0]}
  RF:
    max_isometric_force: 3000.0
    optimal_ce_length: 0.081
    tendon_slack_length: 0.340
    force_length_width: 0.56
    tendon_strain_at_max_force: 0.04
    mtc_length: {ankle: [0, 0, 0], knee: [0.30805311, 0.042, 0], hip: [0.10995574, 0.035, 0]}
  GLU:
    max_isometric_force: 5000.0
    optimal_ce_length: 0.200
    tendon_slack_length: 0.150
    force_length_width: 0.56
    tendon_strain_at_max_force: 0.04
    mtc_length: {ankle: [0, 0, 0], knee: [0, 0, 0], hip: [0.25522126, -0.062, 0]}
  HAM:
    max_isometric_force: 4000.0
    optimal_ce_length: 0.104
    tendon_slack_length: 0.370
    force_length_width: 0.56
    tendon_strain_at_max_force: 0.04
    mtc_length: {ankle: [0, 0, 0], knee: [0.081681409, -0.026, 0], hip: [0.32809737, -0.077, 0]}
