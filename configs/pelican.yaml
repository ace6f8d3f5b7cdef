# yaml-language-server: $schema=config.schema.json
# The paper's task scaled to the smaller Pelican arm (reach 0.52 m)
#
# The task scaled by 0.578 to the reach of the Pelican arm (Kelly, Santibanez & Loria 2005):
# circle of radius 0.1156 m about (0.184, 0.184) m, starting at x(0) = (0.3676, 0),
# which is q(0) = (45, 90) deg as on the CICESE arm. The speed is scaled by the same factor.
# vfc-hil has no friction values or torque limits for the Pelican: the preset and the defaults
# keep the CICESE values, an assumption to replace with the bench's own identification
# (docs/model.md, The two arms).
#
#   vfc-hil simulate --config pelican.yaml [--controller two_loop]
#
# Every key is documented in vfc_hil/defaults.yaml; keys left out take those defaults.
arm:
  name: pelican
  preset: pelican

field:
  center_m: [0.184, 0.184]
  radius_m: 0.1156
  speed_mps: 0.0578
  blend_width_m: 0.01156

plant:
  coulomb_friction: true
  encoder_counts_per_rev: [1024000, 655360]
  initial_q_deg: [45, 90]

run:
  # With the CICESE friction on this smaller arm the steady-state peak is about 8 mm: a band
  # that the steady state stays inside, so that the settling time (about 3.3 s) means something.
  settle_band_m: 0.01
  steady_state_from_s: 5
