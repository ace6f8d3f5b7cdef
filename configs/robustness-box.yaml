# The box of plants: the controller's model kept, the plant anywhere in a box about it
#
#   vfc-hil sweep --suite robustness-box [--config arm-robust] [--grid controller.kind=...]
#
# A suite for `vfc-hil sweep` (docs/sweep.md, The box of plants), not a configuration: each
# case is `simulate` of the base with the case's keys set. The controller keeps the CICESE
# model it is told (arm); the simulated plant (plant.*) and the field's speed range over the
# box, each side a factor on the CICESE preset's numbers (vfc_hil/control/arm.py):
#   Coulomb friction [7.17, 1.734] N m       x0.25 to x3          (Fc x)
#   Stribeck static level over Coulomb's     1 to 2.5             (Fs/Fc; 1: Coulomb's curve)
#   Stribeck velocity, both joints           0.005 to 0.05 rad/s  (vs, even in log scale)
#   position ripple of the dry friction      0 to 0.4             (ripple)
#   ripple cycles a revolution, both joints  1 to 30              (n)
#   link 2's mass 3.880 kg (a payload)       x1 to x1.5           (m2 x)
#   inertias [1.266, 0.093] kg m^2, alike    x1 to x1.6           (I x)
#   viscous friction [2.288, 0.175] N m s    x0.5 to x3           (Fv x)
#   actuation delay                          0 to 3 periods       (delay; the base's is 1)
#   encoders [1024000, 655360] counts/rev    /1 to /16, alike     (enc /, even in log scale)
#   the field's speed                        0.1 to 0.3 m/s       (V0; the base's is 0.1)
# Every case but the nominal one sets them all (plant.friction.model stribeck: with Fs/Fc 1
# it is Coulomb's). corner-00 .. corner-31: a two-level fractional factorial of the 11
# sides, 2^(11-6) of resolution IV, the all-low corner first and the all-high one last.
# lhs-00 .. lhs-63: a maximin Latin hypercube, seed 23. Each case's comment gives its
# factors. Generated, do not edit: tools/make_box_suite.py (its docstring says how), seed 23:
#
#   python tools/make_box_suite.py
schema: vfc-hil/suite/1
base: arm
cases:
  - name: nominal  # the base itself: the plant is the controller's arm
  - name: corner-00
    # Fc x0.25, Fs/Fc 1, vs 0.005, ripple 0, n 1
    # m2 x1, I x1, Fv x0.5, delay 0, enc /1, V0 0.1
    set:
      plant.arm.coulomb_friction_nm: [1.7925, 0.4335]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 1.0
      plant.friction.stribeck_velocity_rad_s: [0.005, 0.005]
      plant.friction.ripple_fraction: 0.0
      plant.friction.ripple_cycles_per_rev: [1, 1]
      plant.arm.mass_kg: [23.902, 3.88]
      plant.arm.inertia_kgm2: [1.266, 0.093]
      plant.arm.viscous_friction_nms: [1.144, 0.0875]
      plant.actuation_delay_cycles: 0
      plant.encoder_counts_per_rev: [1024000, 655360]
      field.speed_mps: 0.1
  - name: corner-01
    # Fc x3, Fs/Fc 1, vs 0.005, ripple 0, n 1
    # m2 x1.5, I x1.6, Fv x3, delay 3, enc /1, V0 0.1
    set:
      plant.arm.coulomb_friction_nm: [21.51, 5.202]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 1.0
      plant.friction.stribeck_velocity_rad_s: [0.005, 0.005]
      plant.friction.ripple_fraction: 0.0
      plant.friction.ripple_cycles_per_rev: [1, 1]
      plant.arm.mass_kg: [23.902, 5.82]
      plant.arm.inertia_kgm2: [2.0256, 0.1488]
      plant.arm.viscous_friction_nms: [6.864, 0.525]
      plant.actuation_delay_cycles: 3
      plant.encoder_counts_per_rev: [1024000, 655360]
      field.speed_mps: 0.1
  - name: corner-02
    # Fc x0.25, Fs/Fc 2.5, vs 0.005, ripple 0, n 1
    # m2 x1.5, I x1.6, Fv x3, delay 0, enc /16, V0 0.1
    set:
      plant.arm.coulomb_friction_nm: [1.7925, 0.4335]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 2.5
      plant.friction.stribeck_velocity_rad_s: [0.005, 0.005]
      plant.friction.ripple_fraction: 0.0
      plant.friction.ripple_cycles_per_rev: [1, 1]
      plant.arm.mass_kg: [23.902, 5.82]
      plant.arm.inertia_kgm2: [2.0256, 0.1488]
      plant.arm.viscous_friction_nms: [6.864, 0.525]
      plant.actuation_delay_cycles: 0
      plant.encoder_counts_per_rev: [64000, 40960]
      field.speed_mps: 0.1
  - name: corner-03
    # Fc x3, Fs/Fc 2.5, vs 0.005, ripple 0, n 1
    # m2 x1, I x1, Fv x0.5, delay 3, enc /16, V0 0.1
    set:
      plant.arm.coulomb_friction_nm: [21.51, 5.202]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 2.5
      plant.friction.stribeck_velocity_rad_s: [0.005, 0.005]
      plant.friction.ripple_fraction: 0.0
      plant.friction.ripple_cycles_per_rev: [1, 1]
      plant.arm.mass_kg: [23.902, 3.88]
      plant.arm.inertia_kgm2: [1.266, 0.093]
      plant.arm.viscous_friction_nms: [1.144, 0.0875]
      plant.actuation_delay_cycles: 3
      plant.encoder_counts_per_rev: [64000, 40960]
      field.speed_mps: 0.1
  - name: corner-04
    # Fc x0.25, Fs/Fc 1, vs 0.05, ripple 0, n 1
    # m2 x1.5, I x1.6, Fv x0.5, delay 3, enc /1, V0 0.3
    set:
      plant.arm.coulomb_friction_nm: [1.7925, 0.4335]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 1.0
      plant.friction.stribeck_velocity_rad_s: [0.05, 0.05]
      plant.friction.ripple_fraction: 0.0
      plant.friction.ripple_cycles_per_rev: [1, 1]
      plant.arm.mass_kg: [23.902, 5.82]
      plant.arm.inertia_kgm2: [2.0256, 0.1488]
      plant.arm.viscous_friction_nms: [1.144, 0.0875]
      plant.actuation_delay_cycles: 3
      plant.encoder_counts_per_rev: [1024000, 655360]
      field.speed_mps: 0.3
  - name: corner-05
    # Fc x3, Fs/Fc 1, vs 0.05, ripple 0, n 1
    # m2 x1, I x1, Fv x3, delay 0, enc /1, V0 0.3
    set:
      plant.arm.coulomb_friction_nm: [21.51, 5.202]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 1.0
      plant.friction.stribeck_velocity_rad_s: [0.05, 0.05]
      plant.friction.ripple_fraction: 0.0
      plant.friction.ripple_cycles_per_rev: [1, 1]
      plant.arm.mass_kg: [23.902, 3.88]
      plant.arm.inertia_kgm2: [1.266, 0.093]
      plant.arm.viscous_friction_nms: [6.864, 0.525]
      plant.actuation_delay_cycles: 0
      plant.encoder_counts_per_rev: [1024000, 655360]
      field.speed_mps: 0.3
  - name: corner-06
    # Fc x0.25, Fs/Fc 2.5, vs 0.05, ripple 0, n 1
    # m2 x1, I x1, Fv x3, delay 3, enc /16, V0 0.3
    set:
      plant.arm.coulomb_friction_nm: [1.7925, 0.4335]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 2.5
      plant.friction.stribeck_velocity_rad_s: [0.05, 0.05]
      plant.friction.ripple_fraction: 0.0
      plant.friction.ripple_cycles_per_rev: [1, 1]
      plant.arm.mass_kg: [23.902, 3.88]
      plant.arm.inertia_kgm2: [1.266, 0.093]
      plant.arm.viscous_friction_nms: [6.864, 0.525]
      plant.actuation_delay_cycles: 3
      plant.encoder_counts_per_rev: [64000, 40960]
      field.speed_mps: 0.3
  - name: corner-07
    # Fc x3, Fs/Fc 2.5, vs 0.05, ripple 0, n 1
    # m2 x1.5, I x1.6, Fv x0.5, delay 0, enc /16, V0 0.3
    set:
      plant.arm.coulomb_friction_nm: [21.51, 5.202]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 2.5
      plant.friction.stribeck_velocity_rad_s: [0.05, 0.05]
      plant.friction.ripple_fraction: 0.0
      plant.friction.ripple_cycles_per_rev: [1, 1]
      plant.arm.mass_kg: [23.902, 5.82]
      plant.arm.inertia_kgm2: [2.0256, 0.1488]
      plant.arm.viscous_friction_nms: [1.144, 0.0875]
      plant.actuation_delay_cycles: 0
      plant.encoder_counts_per_rev: [64000, 40960]
      field.speed_mps: 0.3
  - name: corner-08
    # Fc x0.25, Fs/Fc 1, vs 0.005, ripple 0.4, n 1
    # m2 x1.5, I x1, Fv x3, delay 0, enc /16, V0 0.3
    set:
      plant.arm.coulomb_friction_nm: [1.7925, 0.4335]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 1.0
      plant.friction.stribeck_velocity_rad_s: [0.005, 0.005]
      plant.friction.ripple_fraction: 0.4
      plant.friction.ripple_cycles_per_rev: [1, 1]
      plant.arm.mass_kg: [23.902, 5.82]
      plant.arm.inertia_kgm2: [1.266, 0.093]
      plant.arm.viscous_friction_nms: [6.864, 0.525]
      plant.actuation_delay_cycles: 0
      plant.encoder_counts_per_rev: [64000, 40960]
      field.speed_mps: 0.3
  - name: corner-09
    # Fc x3, Fs/Fc 1, vs 0.005, ripple 0.4, n 1
    # m2 x1, I x1.6, Fv x0.5, delay 3, enc /16, V0 0.3
    set:
      plant.arm.coulomb_friction_nm: [21.51, 5.202]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 1.0
      plant.friction.stribeck_velocity_rad_s: [0.005, 0.005]
      plant.friction.ripple_fraction: 0.4
      plant.friction.ripple_cycles_per_rev: [1, 1]
      plant.arm.mass_kg: [23.902, 3.88]
      plant.arm.inertia_kgm2: [2.0256, 0.1488]
      plant.arm.viscous_friction_nms: [1.144, 0.0875]
      plant.actuation_delay_cycles: 3
      plant.encoder_counts_per_rev: [64000, 40960]
      field.speed_mps: 0.3
  - name: corner-10
    # Fc x0.25, Fs/Fc 2.5, vs 0.005, ripple 0.4, n 1
    # m2 x1, I x1.6, Fv x0.5, delay 0, enc /1, V0 0.3
    set:
      plant.arm.coulomb_friction_nm: [1.7925, 0.4335]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 2.5
      plant.friction.stribeck_velocity_rad_s: [0.005, 0.005]
      plant.friction.ripple_fraction: 0.4
      plant.friction.ripple_cycles_per_rev: [1, 1]
      plant.arm.mass_kg: [23.902, 3.88]
      plant.arm.inertia_kgm2: [2.0256, 0.1488]
      plant.arm.viscous_friction_nms: [1.144, 0.0875]
      plant.actuation_delay_cycles: 0
      plant.encoder_counts_per_rev: [1024000, 655360]
      field.speed_mps: 0.3
  - name: corner-11
    # Fc x3, Fs/Fc 2.5, vs 0.005, ripple 0.4, n 1
    # m2 x1.5, I x1, Fv x3, delay 3, enc /1, V0 0.3
    set:
      plant.arm.coulomb_friction_nm: [21.51, 5.202]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 2.5
      plant.friction.stribeck_velocity_rad_s: [0.005, 0.005]
      plant.friction.ripple_fraction: 0.4
      plant.friction.ripple_cycles_per_rev: [1, 1]
      plant.arm.mass_kg: [23.902, 5.82]
      plant.arm.inertia_kgm2: [1.266, 0.093]
      plant.arm.viscous_friction_nms: [6.864, 0.525]
      plant.actuation_delay_cycles: 3
      plant.encoder_counts_per_rev: [1024000, 655360]
      field.speed_mps: 0.3
  - name: corner-12
    # Fc x0.25, Fs/Fc 1, vs 0.05, ripple 0.4, n 1
    # m2 x1, I x1.6, Fv x3, delay 3, enc /16, V0 0.1
    set:
      plant.arm.coulomb_friction_nm: [1.7925, 0.4335]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 1.0
      plant.friction.stribeck_velocity_rad_s: [0.05, 0.05]
      plant.friction.ripple_fraction: 0.4
      plant.friction.ripple_cycles_per_rev: [1, 1]
      plant.arm.mass_kg: [23.902, 3.88]
      plant.arm.inertia_kgm2: [2.0256, 0.1488]
      plant.arm.viscous_friction_nms: [6.864, 0.525]
      plant.actuation_delay_cycles: 3
      plant.encoder_counts_per_rev: [64000, 40960]
      field.speed_mps: 0.1
  - name: corner-13
    # Fc x3, Fs/Fc 1, vs 0.05, ripple 0.4, n 1
    # m2 x1.5, I x1, Fv x0.5, delay 0, enc /16, V0 0.1
    set:
      plant.arm.coulomb_friction_nm: [21.51, 5.202]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 1.0
      plant.friction.stribeck_velocity_rad_s: [0.05, 0.05]
      plant.friction.ripple_fraction: 0.4
      plant.friction.ripple_cycles_per_rev: [1, 1]
      plant.arm.mass_kg: [23.902, 5.82]
      plant.arm.inertia_kgm2: [1.266, 0.093]
      plant.arm.viscous_friction_nms: [1.144, 0.0875]
      plant.actuation_delay_cycles: 0
      plant.encoder_counts_per_rev: [64000, 40960]
      field.speed_mps: 0.1
  - name: corner-14
    # Fc x0.25, Fs/Fc 2.5, vs 0.05, ripple 0.4, n 1
    # m2 x1.5, I x1, Fv x0.5, delay 3, enc /1, V0 0.1
    set:
      plant.arm.coulomb_friction_nm: [1.7925, 0.4335]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 2.5
      plant.friction.stribeck_velocity_rad_s: [0.05, 0.05]
      plant.friction.ripple_fraction: 0.4
      plant.friction.ripple_cycles_per_rev: [1, 1]
      plant.arm.mass_kg: [23.902, 5.82]
      plant.arm.inertia_kgm2: [1.266, 0.093]
      plant.arm.viscous_friction_nms: [1.144, 0.0875]
      plant.actuation_delay_cycles: 3
      plant.encoder_counts_per_rev: [1024000, 655360]
      field.speed_mps: 0.1
  - name: corner-15
    # Fc x3, Fs/Fc 2.5, vs 0.05, ripple 0.4, n 1
    # m2 x1, I x1.6, Fv x3, delay 0, enc /1, V0 0.1
    set:
      plant.arm.coulomb_friction_nm: [21.51, 5.202]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 2.5
      plant.friction.stribeck_velocity_rad_s: [0.05, 0.05]
      plant.friction.ripple_fraction: 0.4
      plant.friction.ripple_cycles_per_rev: [1, 1]
      plant.arm.mass_kg: [23.902, 3.88]
      plant.arm.inertia_kgm2: [2.0256, 0.1488]
      plant.arm.viscous_friction_nms: [6.864, 0.525]
      plant.actuation_delay_cycles: 0
      plant.encoder_counts_per_rev: [1024000, 655360]
      field.speed_mps: 0.1
  - name: corner-16
    # Fc x0.25, Fs/Fc 1, vs 0.005, ripple 0, n 30
    # m2 x1.5, I x1, Fv x0.5, delay 3, enc /16, V0 0.3
    set:
      plant.arm.coulomb_friction_nm: [1.7925, 0.4335]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 1.0
      plant.friction.stribeck_velocity_rad_s: [0.005, 0.005]
      plant.friction.ripple_fraction: 0.0
      plant.friction.ripple_cycles_per_rev: [30, 30]
      plant.arm.mass_kg: [23.902, 5.82]
      plant.arm.inertia_kgm2: [1.266, 0.093]
      plant.arm.viscous_friction_nms: [1.144, 0.0875]
      plant.actuation_delay_cycles: 3
      plant.encoder_counts_per_rev: [64000, 40960]
      field.speed_mps: 0.3
  - name: corner-17
    # Fc x3, Fs/Fc 1, vs 0.005, ripple 0, n 30
    # m2 x1, I x1.6, Fv x3, delay 0, enc /16, V0 0.3
    set:
      plant.arm.coulomb_friction_nm: [21.51, 5.202]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 1.0
      plant.friction.stribeck_velocity_rad_s: [0.005, 0.005]
      plant.friction.ripple_fraction: 0.0
      plant.friction.ripple_cycles_per_rev: [30, 30]
      plant.arm.mass_kg: [23.902, 3.88]
      plant.arm.inertia_kgm2: [2.0256, 0.1488]
      plant.arm.viscous_friction_nms: [6.864, 0.525]
      plant.actuation_delay_cycles: 0
      plant.encoder_counts_per_rev: [64000, 40960]
      field.speed_mps: 0.3
  - name: corner-18
    # Fc x0.25, Fs/Fc 2.5, vs 0.005, ripple 0, n 30
    # m2 x1, I x1.6, Fv x3, delay 3, enc /1, V0 0.3
    set:
      plant.arm.coulomb_friction_nm: [1.7925, 0.4335]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 2.5
      plant.friction.stribeck_velocity_rad_s: [0.005, 0.005]
      plant.friction.ripple_fraction: 0.0
      plant.friction.ripple_cycles_per_rev: [30, 30]
      plant.arm.mass_kg: [23.902, 3.88]
      plant.arm.inertia_kgm2: [2.0256, 0.1488]
      plant.arm.viscous_friction_nms: [6.864, 0.525]
      plant.actuation_delay_cycles: 3
      plant.encoder_counts_per_rev: [1024000, 655360]
      field.speed_mps: 0.3
  - name: corner-19
    # Fc x3, Fs/Fc 2.5, vs 0.005, ripple 0, n 30
    # m2 x1.5, I x1, Fv x0.5, delay 0, enc /1, V0 0.3
    set:
      plant.arm.coulomb_friction_nm: [21.51, 5.202]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 2.5
      plant.friction.stribeck_velocity_rad_s: [0.005, 0.005]
      plant.friction.ripple_fraction: 0.0
      plant.friction.ripple_cycles_per_rev: [30, 30]
      plant.arm.mass_kg: [23.902, 5.82]
      plant.arm.inertia_kgm2: [1.266, 0.093]
      plant.arm.viscous_friction_nms: [1.144, 0.0875]
      plant.actuation_delay_cycles: 0
      plant.encoder_counts_per_rev: [1024000, 655360]
      field.speed_mps: 0.3
  - name: corner-20
    # Fc x0.25, Fs/Fc 1, vs 0.05, ripple 0, n 30
    # m2 x1, I x1.6, Fv x0.5, delay 0, enc /16, V0 0.1
    set:
      plant.arm.coulomb_friction_nm: [1.7925, 0.4335]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 1.0
      plant.friction.stribeck_velocity_rad_s: [0.05, 0.05]
      plant.friction.ripple_fraction: 0.0
      plant.friction.ripple_cycles_per_rev: [30, 30]
      plant.arm.mass_kg: [23.902, 3.88]
      plant.arm.inertia_kgm2: [2.0256, 0.1488]
      plant.arm.viscous_friction_nms: [1.144, 0.0875]
      plant.actuation_delay_cycles: 0
      plant.encoder_counts_per_rev: [64000, 40960]
      field.speed_mps: 0.1
  - name: corner-21
    # Fc x3, Fs/Fc 1, vs 0.05, ripple 0, n 30
    # m2 x1.5, I x1, Fv x3, delay 3, enc /16, V0 0.1
    set:
      plant.arm.coulomb_friction_nm: [21.51, 5.202]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 1.0
      plant.friction.stribeck_velocity_rad_s: [0.05, 0.05]
      plant.friction.ripple_fraction: 0.0
      plant.friction.ripple_cycles_per_rev: [30, 30]
      plant.arm.mass_kg: [23.902, 5.82]
      plant.arm.inertia_kgm2: [1.266, 0.093]
      plant.arm.viscous_friction_nms: [6.864, 0.525]
      plant.actuation_delay_cycles: 3
      plant.encoder_counts_per_rev: [64000, 40960]
      field.speed_mps: 0.1
  - name: corner-22
    # Fc x0.25, Fs/Fc 2.5, vs 0.05, ripple 0, n 30
    # m2 x1.5, I x1, Fv x3, delay 0, enc /1, V0 0.1
    set:
      plant.arm.coulomb_friction_nm: [1.7925, 0.4335]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 2.5
      plant.friction.stribeck_velocity_rad_s: [0.05, 0.05]
      plant.friction.ripple_fraction: 0.0
      plant.friction.ripple_cycles_per_rev: [30, 30]
      plant.arm.mass_kg: [23.902, 5.82]
      plant.arm.inertia_kgm2: [1.266, 0.093]
      plant.arm.viscous_friction_nms: [6.864, 0.525]
      plant.actuation_delay_cycles: 0
      plant.encoder_counts_per_rev: [1024000, 655360]
      field.speed_mps: 0.1
  - name: corner-23
    # Fc x3, Fs/Fc 2.5, vs 0.05, ripple 0, n 30
    # m2 x1, I x1.6, Fv x0.5, delay 3, enc /1, V0 0.1
    set:
      plant.arm.coulomb_friction_nm: [21.51, 5.202]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 2.5
      plant.friction.stribeck_velocity_rad_s: [0.05, 0.05]
      plant.friction.ripple_fraction: 0.0
      plant.friction.ripple_cycles_per_rev: [30, 30]
      plant.arm.mass_kg: [23.902, 3.88]
      plant.arm.inertia_kgm2: [2.0256, 0.1488]
      plant.arm.viscous_friction_nms: [1.144, 0.0875]
      plant.actuation_delay_cycles: 3
      plant.encoder_counts_per_rev: [1024000, 655360]
      field.speed_mps: 0.1
  - name: corner-24
    # Fc x0.25, Fs/Fc 1, vs 0.005, ripple 0.4, n 30
    # m2 x1, I x1, Fv x3, delay 3, enc /1, V0 0.1
    set:
      plant.arm.coulomb_friction_nm: [1.7925, 0.4335]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 1.0
      plant.friction.stribeck_velocity_rad_s: [0.005, 0.005]
      plant.friction.ripple_fraction: 0.4
      plant.friction.ripple_cycles_per_rev: [30, 30]
      plant.arm.mass_kg: [23.902, 3.88]
      plant.arm.inertia_kgm2: [1.266, 0.093]
      plant.arm.viscous_friction_nms: [6.864, 0.525]
      plant.actuation_delay_cycles: 3
      plant.encoder_counts_per_rev: [1024000, 655360]
      field.speed_mps: 0.1
  - name: corner-25
    # Fc x3, Fs/Fc 1, vs 0.005, ripple 0.4, n 30
    # m2 x1.5, I x1.6, Fv x0.5, delay 0, enc /1, V0 0.1
    set:
      plant.arm.coulomb_friction_nm: [21.51, 5.202]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 1.0
      plant.friction.stribeck_velocity_rad_s: [0.005, 0.005]
      plant.friction.ripple_fraction: 0.4
      plant.friction.ripple_cycles_per_rev: [30, 30]
      plant.arm.mass_kg: [23.902, 5.82]
      plant.arm.inertia_kgm2: [2.0256, 0.1488]
      plant.arm.viscous_friction_nms: [1.144, 0.0875]
      plant.actuation_delay_cycles: 0
      plant.encoder_counts_per_rev: [1024000, 655360]
      field.speed_mps: 0.1
  - name: corner-26
    # Fc x0.25, Fs/Fc 2.5, vs 0.005, ripple 0.4, n 30
    # m2 x1.5, I x1.6, Fv x0.5, delay 3, enc /16, V0 0.1
    set:
      plant.arm.coulomb_friction_nm: [1.7925, 0.4335]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 2.5
      plant.friction.stribeck_velocity_rad_s: [0.005, 0.005]
      plant.friction.ripple_fraction: 0.4
      plant.friction.ripple_cycles_per_rev: [30, 30]
      plant.arm.mass_kg: [23.902, 5.82]
      plant.arm.inertia_kgm2: [2.0256, 0.1488]
      plant.arm.viscous_friction_nms: [1.144, 0.0875]
      plant.actuation_delay_cycles: 3
      plant.encoder_counts_per_rev: [64000, 40960]
      field.speed_mps: 0.1
  - name: corner-27
    # Fc x3, Fs/Fc 2.5, vs 0.005, ripple 0.4, n 30
    # m2 x1, I x1, Fv x3, delay 0, enc /16, V0 0.1
    set:
      plant.arm.coulomb_friction_nm: [21.51, 5.202]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 2.5
      plant.friction.stribeck_velocity_rad_s: [0.005, 0.005]
      plant.friction.ripple_fraction: 0.4
      plant.friction.ripple_cycles_per_rev: [30, 30]
      plant.arm.mass_kg: [23.902, 3.88]
      plant.arm.inertia_kgm2: [1.266, 0.093]
      plant.arm.viscous_friction_nms: [6.864, 0.525]
      plant.actuation_delay_cycles: 0
      plant.encoder_counts_per_rev: [64000, 40960]
      field.speed_mps: 0.1
  - name: corner-28
    # Fc x0.25, Fs/Fc 1, vs 0.05, ripple 0.4, n 30
    # m2 x1.5, I x1.6, Fv x3, delay 0, enc /1, V0 0.3
    set:
      plant.arm.coulomb_friction_nm: [1.7925, 0.4335]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 1.0
      plant.friction.stribeck_velocity_rad_s: [0.05, 0.05]
      plant.friction.ripple_fraction: 0.4
      plant.friction.ripple_cycles_per_rev: [30, 30]
      plant.arm.mass_kg: [23.902, 5.82]
      plant.arm.inertia_kgm2: [2.0256, 0.1488]
      plant.arm.viscous_friction_nms: [6.864, 0.525]
      plant.actuation_delay_cycles: 0
      plant.encoder_counts_per_rev: [1024000, 655360]
      field.speed_mps: 0.3
  - name: corner-29
    # Fc x3, Fs/Fc 1, vs 0.05, ripple 0.4, n 30
    # m2 x1, I x1, Fv x0.5, delay 3, enc /1, V0 0.3
    set:
      plant.arm.coulomb_friction_nm: [21.51, 5.202]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 1.0
      plant.friction.stribeck_velocity_rad_s: [0.05, 0.05]
      plant.friction.ripple_fraction: 0.4
      plant.friction.ripple_cycles_per_rev: [30, 30]
      plant.arm.mass_kg: [23.902, 3.88]
      plant.arm.inertia_kgm2: [1.266, 0.093]
      plant.arm.viscous_friction_nms: [1.144, 0.0875]
      plant.actuation_delay_cycles: 3
      plant.encoder_counts_per_rev: [1024000, 655360]
      field.speed_mps: 0.3
  - name: corner-30
    # Fc x0.25, Fs/Fc 2.5, vs 0.05, ripple 0.4, n 30
    # m2 x1, I x1, Fv x0.5, delay 0, enc /16, V0 0.3
    set:
      plant.arm.coulomb_friction_nm: [1.7925, 0.4335]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 2.5
      plant.friction.stribeck_velocity_rad_s: [0.05, 0.05]
      plant.friction.ripple_fraction: 0.4
      plant.friction.ripple_cycles_per_rev: [30, 30]
      plant.arm.mass_kg: [23.902, 3.88]
      plant.arm.inertia_kgm2: [1.266, 0.093]
      plant.arm.viscous_friction_nms: [1.144, 0.0875]
      plant.actuation_delay_cycles: 0
      plant.encoder_counts_per_rev: [64000, 40960]
      field.speed_mps: 0.3
  - name: corner-31
    # Fc x3, Fs/Fc 2.5, vs 0.05, ripple 0.4, n 30
    # m2 x1.5, I x1.6, Fv x3, delay 3, enc /16, V0 0.3
    set:
      plant.arm.coulomb_friction_nm: [21.51, 5.202]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 2.5
      plant.friction.stribeck_velocity_rad_s: [0.05, 0.05]
      plant.friction.ripple_fraction: 0.4
      plant.friction.ripple_cycles_per_rev: [30, 30]
      plant.arm.mass_kg: [23.902, 5.82]
      plant.arm.inertia_kgm2: [2.0256, 0.1488]
      plant.arm.viscous_friction_nms: [6.864, 0.525]
      plant.actuation_delay_cycles: 3
      plant.encoder_counts_per_rev: [64000, 40960]
      field.speed_mps: 0.3
  - name: lhs-00
    # Fc x2.8, Fs/Fc 2.31, vs 0.0112, ripple 0.0746, n 21
    # m2 x1.17, I x1.42, Fv x2.22, delay 0, enc /4.78, V0 0.258
    set:
      plant.arm.coulomb_friction_nm: [20.076, 4.8552]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 2.31
      plant.friction.stribeck_velocity_rad_s: [0.0112, 0.0112]
      plant.friction.ripple_fraction: 0.0746
      plant.friction.ripple_cycles_per_rev: [21, 21]
      plant.arm.mass_kg: [23.902, 4.5396]
      plant.arm.inertia_kgm2: [1.79772, 0.13206]
      plant.arm.viscous_friction_nms: [5.07936, 0.3885]
      plant.actuation_delay_cycles: 0
      plant.encoder_counts_per_rev: [214226, 137105]
      field.speed_mps: 0.258
  - name: lhs-01
    # Fc x0.772, Fs/Fc 2.31, vs 0.0311, ripple 0.0607, n 14
    # m2 x1.43, I x1.51, Fv x1.76, delay 0, enc /8.6, V0 0.3
    set:
      plant.arm.coulomb_friction_nm: [5.53524, 1.33865]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 2.31
      plant.friction.stribeck_velocity_rad_s: [0.0311, 0.0311]
      plant.friction.ripple_fraction: 0.0607
      plant.friction.ripple_cycles_per_rev: [14, 14]
      plant.arm.mass_kg: [23.902, 5.5484]
      plant.arm.inertia_kgm2: [1.91166, 0.14043]
      plant.arm.viscous_friction_nms: [4.02688, 0.308]
      plant.actuation_delay_cycles: 0
      plant.encoder_counts_per_rev: [119070, 76205]
      field.speed_mps: 0.3
  - name: lhs-02
    # Fc x2.09, Fs/Fc 1.54, vs 0.0444, ripple 0.0874, n 1
    # m2 x1.26, I x1.14, Fv x0.812, delay 1, enc /5.12, V0 0.216
    set:
      plant.arm.coulomb_friction_nm: [14.9853, 3.62406]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 1.54
      plant.friction.stribeck_velocity_rad_s: [0.0444, 0.0444]
      plant.friction.ripple_fraction: 0.0874
      plant.friction.ripple_cycles_per_rev: [1, 1]
      plant.arm.mass_kg: [23.902, 4.8888]
      plant.arm.inertia_kgm2: [1.44324, 0.10602]
      plant.arm.viscous_friction_nms: [1.85786, 0.1421]
      plant.actuation_delay_cycles: 1
      plant.encoder_counts_per_rev: [200000, 128000]
      field.speed_mps: 0.216
  - name: lhs-03
    # Fc x2.14, Fs/Fc 1.46, vs 0.0348, ripple 0.165, n 11
    # m2 x1.22, I x1.2, Fv x1.67, delay 2, enc /13, V0 0.155
    set:
      plant.arm.coulomb_friction_nm: [15.3438, 3.71076]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 1.46
      plant.friction.stribeck_velocity_rad_s: [0.0348, 0.0348]
      plant.friction.ripple_fraction: 0.165
      plant.friction.ripple_cycles_per_rev: [11, 11]
      plant.arm.mass_kg: [23.902, 4.7336]
      plant.arm.inertia_kgm2: [1.5192, 0.1116]
      plant.arm.viscous_friction_nms: [3.82096, 0.29225]
      plant.actuation_delay_cycles: 2
      plant.encoder_counts_per_rev: [78769, 50412]
      field.speed_mps: 0.155
  - name: lhs-04
    # Fc x0.294, Fs/Fc 2.24, vs 0.0295, ripple 0.307, n 30
    # m2 x1.32, I x1.04, Fv x0.813, delay 0, enc /1.29, V0 0.108
    set:
      plant.arm.coulomb_friction_nm: [2.10798, 0.509796]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 2.24
      plant.friction.stribeck_velocity_rad_s: [0.0295, 0.0295]
      plant.friction.ripple_fraction: 0.307
      plant.friction.ripple_cycles_per_rev: [30, 30]
      plant.arm.mass_kg: [23.902, 5.1216]
      plant.arm.inertia_kgm2: [1.31664, 0.09672]
      plant.arm.viscous_friction_nms: [1.86014, 0.142275]
      plant.actuation_delay_cycles: 0
      plant.encoder_counts_per_rev: [793798, 508031]
      field.speed_mps: 0.108
  - name: lhs-05
    # Fc x1.87, Fs/Fc 2.43, vs 0.0361, ripple 0.387, n 24
    # m2 x1.19, I x1.35, Fv x1.06, delay 2, enc /14.6, V0 0.225
    set:
      plant.arm.coulomb_friction_nm: [13.4079, 3.24258]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 2.43
      plant.friction.stribeck_velocity_rad_s: [0.0361, 0.0361]
      plant.friction.ripple_fraction: 0.387
      plant.friction.ripple_cycles_per_rev: [24, 24]
      plant.arm.mass_kg: [23.902, 4.6172]
      plant.arm.inertia_kgm2: [1.7091, 0.12555]
      plant.arm.viscous_friction_nms: [2.42528, 0.1855]
      plant.actuation_delay_cycles: 2
      plant.encoder_counts_per_rev: [70137, 44888]
      field.speed_mps: 0.225
  - name: lhs-06
    # Fc x2.4, Fs/Fc 1.23, vs 0.00859, ripple 0.103, n 11
    # m2 x1.5, I x1.03, Fv x1.38, delay 3, enc /3.75, V0 0.269
    set:
      plant.arm.coulomb_friction_nm: [17.208, 4.1616]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 1.23
      plant.friction.stribeck_velocity_rad_s: [0.00859, 0.00859]
      plant.friction.ripple_fraction: 0.103
      plant.friction.ripple_cycles_per_rev: [11, 11]
      plant.arm.mass_kg: [23.902, 5.82]
      plant.arm.inertia_kgm2: [1.30398, 0.09579]
      plant.arm.viscous_friction_nms: [3.15744, 0.2415]
      plant.actuation_delay_cycles: 3
      plant.encoder_counts_per_rev: [273067, 174763]
      field.speed_mps: 0.269
  - name: lhs-07
    # Fc x0.551, Fs/Fc 1.92, vs 0.00714, ripple 0.217, n 18
    # m2 x1.29, I x1.54, Fv x1.7, delay 0, enc /2.6, V0 0.11
    set:
      plant.arm.coulomb_friction_nm: [3.95067, 0.955434]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 1.92
      plant.friction.stribeck_velocity_rad_s: [0.00714, 0.00714]
      plant.friction.ripple_fraction: 0.217
      plant.friction.ripple_cycles_per_rev: [18, 18]
      plant.arm.mass_kg: [23.902, 5.0052]
      plant.arm.inertia_kgm2: [1.94964, 0.14322]
      plant.arm.viscous_friction_nms: [3.8896, 0.2975]
      plant.actuation_delay_cycles: 0
      plant.encoder_counts_per_rev: [393846, 252062]
      field.speed_mps: 0.11
  - name: lhs-08
    # Fc x0.986, Fs/Fc 2.24, vs 0.0143, ripple 0.155, n 26
    # m2 x1.08, I x1.49, Fv x2.37, delay 0, enc /4.73, V0 0.137
    set:
      plant.arm.coulomb_friction_nm: [7.06962, 1.70972]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 2.24
      plant.friction.stribeck_velocity_rad_s: [0.0143, 0.0143]
      plant.friction.ripple_fraction: 0.155
      plant.friction.ripple_cycles_per_rev: [26, 26]
      plant.arm.mass_kg: [23.902, 4.1904]
      plant.arm.inertia_kgm2: [1.88634, 0.13857]
      plant.arm.viscous_friction_nms: [5.42256, 0.41475]
      plant.actuation_delay_cycles: 0
      plant.encoder_counts_per_rev: [216490, 138554]
      field.speed_mps: 0.137
  - name: lhs-09
    # Fc x0.846, Fs/Fc 2.45, vs 0.028, ripple 0.365, n 3
    # m2 x1.23, I x1.48, Fv x1.43, delay 3, enc /1.22, V0 0.219
    set:
      plant.arm.coulomb_friction_nm: [6.06582, 1.46696]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 2.45
      plant.friction.stribeck_velocity_rad_s: [0.028, 0.028]
      plant.friction.ripple_fraction: 0.365
      plant.friction.ripple_cycles_per_rev: [3, 3]
      plant.arm.mass_kg: [23.902, 4.7724]
      plant.arm.inertia_kgm2: [1.87368, 0.13764]
      plant.arm.viscous_friction_nms: [3.27184, 0.25025]
      plant.actuation_delay_cycles: 3
      plant.encoder_counts_per_rev: [839344, 537180]
      field.speed_mps: 0.219
  - name: lhs-10
    # Fc x0.604, Fs/Fc 1.21, vs 0.0162, ripple 0.204, n 22
    # m2 x1.4, I x1.3, Fv x2.01, delay 3, enc /1.4, V0 0.143
    set:
      plant.arm.coulomb_friction_nm: [4.33068, 1.04734]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 1.21
      plant.friction.stribeck_velocity_rad_s: [0.0162, 0.0162]
      plant.friction.ripple_fraction: 0.204
      plant.friction.ripple_cycles_per_rev: [22, 22]
      plant.arm.mass_kg: [23.902, 5.432]
      plant.arm.inertia_kgm2: [1.6458, 0.1209]
      plant.arm.viscous_friction_nms: [4.59888, 0.35175]
      plant.actuation_delay_cycles: 3
      plant.encoder_counts_per_rev: [731429, 468114]
      field.speed_mps: 0.143
  - name: lhs-11
    # Fc x1.25, Fs/Fc 1.95, vs 0.00572, ripple 0.144, n 6
    # m2 x1.01, I x1.54, Fv x1.11, delay 1, enc /5.21, V0 0.233
    set:
      plant.arm.coulomb_friction_nm: [8.9625, 2.1675]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 1.95
      plant.friction.stribeck_velocity_rad_s: [0.00572, 0.00572]
      plant.friction.ripple_fraction: 0.144
      plant.friction.ripple_cycles_per_rev: [6, 6]
      plant.arm.mass_kg: [23.902, 3.9188]
      plant.arm.inertia_kgm2: [1.94964, 0.14322]
      plant.arm.viscous_friction_nms: [2.53968, 0.19425]
      plant.actuation_delay_cycles: 1
      plant.encoder_counts_per_rev: [196545, 125789]
      field.speed_mps: 0.233
  - name: lhs-12
    # Fc x1.76, Fs/Fc 1.86, vs 0.0107, ripple 0.238, n 27
    # m2 x1.3, I x1.12, Fv x2.98, delay 1, enc /3.32, V0 0.176
    set:
      plant.arm.coulomb_friction_nm: [12.6192, 3.05184]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 1.86
      plant.friction.stribeck_velocity_rad_s: [0.0107, 0.0107]
      plant.friction.ripple_fraction: 0.238
      plant.friction.ripple_cycles_per_rev: [27, 27]
      plant.arm.mass_kg: [23.902, 5.044]
      plant.arm.inertia_kgm2: [1.41792, 0.10416]
      plant.arm.viscous_friction_nms: [6.81824, 0.5215]
      plant.actuation_delay_cycles: 1
      plant.encoder_counts_per_rev: [308434, 197398]
      field.speed_mps: 0.176
  - name: lhs-13
    # Fc x0.336, Fs/Fc 1.1, vs 0.0121, ripple 0.372, n 17
    # m2 x1.08, I x1.21, Fv x2.88, delay 3, enc /1.16, V0 0.275
    set:
      plant.arm.coulomb_friction_nm: [2.40912, 0.582624]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 1.1
      plant.friction.stribeck_velocity_rad_s: [0.0121, 0.0121]
      plant.friction.ripple_fraction: 0.372
      plant.friction.ripple_cycles_per_rev: [17, 17]
      plant.arm.mass_kg: [23.902, 4.1904]
      plant.arm.inertia_kgm2: [1.53186, 0.11253]
      plant.arm.viscous_friction_nms: [6.58944, 0.504]
      plant.actuation_delay_cycles: 3
      plant.encoder_counts_per_rev: [882759, 564966]
      field.speed_mps: 0.275
  - name: lhs-14
    # Fc x2.84, Fs/Fc 1.81, vs 0.00678, ripple 0.26, n 28
    # m2 x1.42, I x1.4, Fv x0.953, delay 0, enc /5.85, V0 0.159
    set:
      plant.arm.coulomb_friction_nm: [20.3628, 4.92456]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 1.81
      plant.friction.stribeck_velocity_rad_s: [0.00678, 0.00678]
      plant.friction.ripple_fraction: 0.26
      plant.friction.ripple_cycles_per_rev: [28, 28]
      plant.arm.mass_kg: [23.902, 5.5096]
      plant.arm.inertia_kgm2: [1.7724, 0.1302]
      plant.arm.viscous_friction_nms: [2.18046, 0.166775]
      plant.actuation_delay_cycles: 0
      plant.encoder_counts_per_rev: [175043, 112027]
      field.speed_mps: 0.159
  - name: lhs-15
    # Fc x2.19, Fs/Fc 2.42, vs 0.00628, ripple 0.269, n 13
    # m2 x1.2, I x1.12, Fv x2.78, delay 0, enc /4.5, V0 0.162
    set:
      plant.arm.coulomb_friction_nm: [15.7023, 3.79746]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 2.42
      plant.friction.stribeck_velocity_rad_s: [0.00628, 0.00628]
      plant.friction.ripple_fraction: 0.269
      plant.friction.ripple_cycles_per_rev: [13, 13]
      plant.arm.mass_kg: [23.902, 4.656]
      plant.arm.inertia_kgm2: [1.41792, 0.10416]
      plant.arm.viscous_friction_nms: [6.36064, 0.4865]
      plant.actuation_delay_cycles: 0
      plant.encoder_counts_per_rev: [227556, 145636]
      field.speed_mps: 0.162
  - name: lhs-16
    # Fc x1.91, Fs/Fc 1.14, vs 0.0124, ripple 0.114, n 3
    # m2 x1.22, I x1.07, Fv x2.92, delay 2, enc /1.03, V0 0.134
    set:
      plant.arm.coulomb_friction_nm: [13.6947, 3.31194]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 1.14
      plant.friction.stribeck_velocity_rad_s: [0.0124, 0.0124]
      plant.friction.ripple_fraction: 0.114
      plant.friction.ripple_cycles_per_rev: [3, 3]
      plant.arm.mass_kg: [23.902, 4.7336]
      plant.arm.inertia_kgm2: [1.35462, 0.09951]
      plant.arm.viscous_friction_nms: [6.68096, 0.511]
      plant.actuation_delay_cycles: 2
      plant.encoder_counts_per_rev: [994175, 636272]
      field.speed_mps: 0.134
  - name: lhs-17
    # Fc x1.93, Fs/Fc 1.54, vs 0.0177, ripple 0.173, n 8
    # m2 x1.33, I x1.27, Fv x1.48, delay 2, enc /7.07, V0 0.291
    set:
      plant.arm.coulomb_friction_nm: [13.8381, 3.34662]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 1.54
      plant.friction.stribeck_velocity_rad_s: [0.0177, 0.0177]
      plant.friction.ripple_fraction: 0.173
      plant.friction.ripple_cycles_per_rev: [8, 8]
      plant.arm.mass_kg: [23.902, 5.1604]
      plant.arm.inertia_kgm2: [1.60782, 0.11811]
      plant.arm.viscous_friction_nms: [3.38624, 0.259]
      plant.actuation_delay_cycles: 2
      plant.encoder_counts_per_rev: [144837, 92696]
      field.speed_mps: 0.291
  - name: lhs-18
    # Fc x0.721, Fs/Fc 1.13, vs 0.0199, ripple 0.0949, n 10
    # m2 x1.12, I x1.57, Fv x0.513, delay 2, enc /1.07, V0 0.188
    set:
      plant.arm.coulomb_friction_nm: [5.16957, 1.25021]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 1.13
      plant.friction.stribeck_velocity_rad_s: [0.0199, 0.0199]
      plant.friction.ripple_fraction: 0.0949
      plant.friction.ripple_cycles_per_rev: [10, 10]
      plant.arm.mass_kg: [23.902, 4.3456]
      plant.arm.inertia_kgm2: [1.98762, 0.14601]
      plant.arm.viscous_friction_nms: [1.17374, 0.089775]
      plant.actuation_delay_cycles: 2
      plant.encoder_counts_per_rev: [957009, 612486]
      field.speed_mps: 0.188
  - name: lhs-19
    # Fc x0.666, Fs/Fc 1.76, vs 0.0153, ripple 0.285, n 12
    # m2 x1.46, I x1.35, Fv x2.7, delay 0, enc /2.02, V0 0.243
    set:
      plant.arm.coulomb_friction_nm: [4.77522, 1.15484]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 1.76
      plant.friction.stribeck_velocity_rad_s: [0.0153, 0.0153]
      plant.friction.ripple_fraction: 0.285
      plant.friction.ripple_cycles_per_rev: [12, 12]
      plant.arm.mass_kg: [23.902, 5.6648]
      plant.arm.inertia_kgm2: [1.7091, 0.12555]
      plant.arm.viscous_friction_nms: [6.1776, 0.4725]
      plant.actuation_delay_cycles: 0
      plant.encoder_counts_per_rev: [506931, 324436]
      field.speed_mps: 0.243
  - name: lhs-20
    # Fc x2.46, Fs/Fc 1.68, vs 0.0488, ripple 0.335, n 12
    # m2 x1.06, I x1.01, Fv x1.74, delay 3, enc /5.59, V0 0.288
    set:
      plant.arm.coulomb_friction_nm: [17.6382, 4.26564]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 1.68
      plant.friction.stribeck_velocity_rad_s: [0.0488, 0.0488]
      plant.friction.ripple_fraction: 0.335
      plant.friction.ripple_cycles_per_rev: [12, 12]
      plant.arm.mass_kg: [23.902, 4.1128]
      plant.arm.inertia_kgm2: [1.27866, 0.09393]
      plant.arm.viscous_friction_nms: [3.98112, 0.3045]
      plant.actuation_delay_cycles: 3
      plant.encoder_counts_per_rev: [183184, 117238]
      field.speed_mps: 0.288
  - name: lhs-21
    # Fc x2.11, Fs/Fc 1.67, vs 0.00807, ripple 0.12, n 2
    # m2 x1.07, I x1.3, Fv x2.68, delay 1, enc /2.32, V0 0.186
    set:
      plant.arm.coulomb_friction_nm: [15.1287, 3.65874]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 1.67
      plant.friction.stribeck_velocity_rad_s: [0.00807, 0.00807]
      plant.friction.ripple_fraction: 0.12
      plant.friction.ripple_cycles_per_rev: [2, 2]
      plant.arm.mass_kg: [23.902, 4.1516]
      plant.arm.inertia_kgm2: [1.6458, 0.1209]
      plant.arm.viscous_friction_nms: [6.13184, 0.469]
      plant.actuation_delay_cycles: 1
      plant.encoder_counts_per_rev: [441379, 282483]
      field.speed_mps: 0.186
  - name: lhs-22
    # Fc x2.9, Fs/Fc 2.13, vs 0.0207, ripple 0.376, n 18
    # m2 x1.47, I x1.08, Fv x2.13, delay 2, enc /2.57, V0 0.281
    set:
      plant.arm.coulomb_friction_nm: [20.793, 5.0286]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 2.13
      plant.friction.stribeck_velocity_rad_s: [0.0207, 0.0207]
      plant.friction.ripple_fraction: 0.376
      plant.friction.ripple_cycles_per_rev: [18, 18]
      plant.arm.mass_kg: [23.902, 5.7036]
      plant.arm.inertia_kgm2: [1.36728, 0.10044]
      plant.arm.viscous_friction_nms: [4.87344, 0.37275]
      plant.actuation_delay_cycles: 2
      plant.encoder_counts_per_rev: [398444, 255004]
      field.speed_mps: 0.281
  - name: lhs-23
    # Fc x2.03, Fs/Fc 1, vs 0.0391, ripple 0.11, n 20
    # m2 x1.02, I x1.51, Fv x2.41, delay 0, enc /8.19, V0 0.113
    set:
      plant.arm.coulomb_friction_nm: [14.5551, 3.52002]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 1.0
      plant.friction.stribeck_velocity_rad_s: [0.0391, 0.0391]
      plant.friction.ripple_fraction: 0.11
      plant.friction.ripple_cycles_per_rev: [20, 20]
      plant.arm.mass_kg: [23.902, 3.9576]
      plant.arm.inertia_kgm2: [1.91166, 0.14043]
      plant.arm.viscous_friction_nms: [5.51408, 0.42175]
      plant.actuation_delay_cycles: 0
      plant.encoder_counts_per_rev: [125031, 80020]
      field.speed_mps: 0.113
  - name: lhs-24
    # Fc x1.68, Fs/Fc 2.17, vs 0.0461, ripple 0.0373, n 15
    # m2 x1.43, I x1.45, Fv x2.41, delay 2, enc /2.4, V0 0.231
    set:
      plant.arm.coulomb_friction_nm: [12.0456, 2.91312]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 2.17
      plant.friction.stribeck_velocity_rad_s: [0.0461, 0.0461]
      plant.friction.ripple_fraction: 0.0373
      plant.friction.ripple_cycles_per_rev: [15, 15]
      plant.arm.mass_kg: [23.902, 5.5484]
      plant.arm.inertia_kgm2: [1.8357, 0.13485]
      plant.arm.viscous_friction_nms: [5.51408, 0.42175]
      plant.actuation_delay_cycles: 2
      plant.encoder_counts_per_rev: [426667, 273067]
      field.speed_mps: 0.231
  - name: lhs-25
    # Fc x2.54, Fs/Fc 1.87, vs 0.00969, ripple 0.254, n 6
    # m2 x1.15, I x1.48, Fv x2.6, delay 3, enc /1.53, V0 0.216
    set:
      plant.arm.coulomb_friction_nm: [18.2118, 4.40436]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 1.87
      plant.friction.stribeck_velocity_rad_s: [0.00969, 0.00969]
      plant.friction.ripple_fraction: 0.254
      plant.friction.ripple_cycles_per_rev: [6, 6]
      plant.arm.mass_kg: [23.902, 4.462]
      plant.arm.inertia_kgm2: [1.87368, 0.13764]
      plant.arm.viscous_friction_nms: [5.9488, 0.455]
      plant.actuation_delay_cycles: 3
      plant.encoder_counts_per_rev: [669281, 428340]
      field.speed_mps: 0.216
  - name: lhs-26
    # Fc x0.277, Fs/Fc 2.12, vs 0.00578, ripple 0.0463, n 2
    # m2 x1.46, I x1.59, Fv x1.53, delay 3, enc /1.95, V0 0.124
    set:
      plant.arm.coulomb_friction_nm: [1.98609, 0.480318]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 2.12
      plant.friction.stribeck_velocity_rad_s: [0.00578, 0.00578]
      plant.friction.ripple_fraction: 0.0463
      plant.friction.ripple_cycles_per_rev: [2, 2]
      plant.arm.mass_kg: [23.902, 5.6648]
      plant.arm.inertia_kgm2: [2.01294, 0.14787]
      plant.arm.viscous_friction_nms: [3.50064, 0.26775]
      plant.actuation_delay_cycles: 3
      plant.encoder_counts_per_rev: [525128, 336082]
      field.speed_mps: 0.124
  - name: lhs-27
    # Fc x1.43, Fs/Fc 1.41, vs 0.0147, ripple 0.247, n 20
    # m2 x1.27, I x1.18, Fv x1.02, delay 0, enc /4.07, V0 0.283
    set:
      plant.arm.coulomb_friction_nm: [10.2531, 2.47962]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 1.41
      plant.friction.stribeck_velocity_rad_s: [0.0147, 0.0147]
      plant.friction.ripple_fraction: 0.247
      plant.friction.ripple_cycles_per_rev: [20, 20]
      plant.arm.mass_kg: [23.902, 4.9276]
      plant.arm.inertia_kgm2: [1.49388, 0.10974]
      plant.arm.viscous_friction_nms: [2.33376, 0.1785]
      plant.actuation_delay_cycles: 0
      plant.encoder_counts_per_rev: [251597, 161022]
      field.speed_mps: 0.283
  - name: lhs-28
    # Fc x0.921, Fs/Fc 2.48, vs 0.0164, ripple 0.00793, n 7
    # m2 x1.18, I x1.58, Fv x0.743, delay 0, enc /10.4, V0 0.164
    set:
      plant.arm.coulomb_friction_nm: [6.60357, 1.59701]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 2.48
      plant.friction.stribeck_velocity_rad_s: [0.0164, 0.0164]
      plant.friction.ripple_fraction: 0.00793
      plant.friction.ripple_cycles_per_rev: [7, 7]
      plant.arm.mass_kg: [23.902, 4.5784]
      plant.arm.inertia_kgm2: [2.00028, 0.14694]
      plant.arm.viscous_friction_nms: [1.69998, 0.130025]
      plant.actuation_delay_cycles: 0
      plant.encoder_counts_per_rev: [98462, 63015]
      field.speed_mps: 0.164
  - name: lhs-29
    # Fc x1.09, Fs/Fc 1.79, vs 0.0129, ripple 0.162, n 2
    # m2 x1.3, I x1.32, Fv x2.75, delay 3, enc /6.23, V0 0.191
    set:
      plant.arm.coulomb_friction_nm: [7.8153, 1.89006]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 1.79
      plant.friction.stribeck_velocity_rad_s: [0.0129, 0.0129]
      plant.friction.ripple_fraction: 0.162
      plant.friction.ripple_cycles_per_rev: [2, 2]
      plant.arm.mass_kg: [23.902, 5.044]
      plant.arm.inertia_kgm2: [1.67112, 0.12276]
      plant.arm.viscous_friction_nms: [6.292, 0.48125]
      plant.actuation_delay_cycles: 3
      plant.encoder_counts_per_rev: [164366, 105194]
      field.speed_mps: 0.191
  - name: lhs-30
    # Fc x1.59, Fs/Fc 1.32, vs 0.00997, ripple 0.189, n 8
    # m2 x1.13, I x1.38, Fv x2.83, delay 3, enc /4.32, V0 0.275
    set:
      plant.arm.coulomb_friction_nm: [11.4003, 2.75706]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 1.32
      plant.friction.stribeck_velocity_rad_s: [0.00997, 0.00997]
      plant.friction.ripple_fraction: 0.189
      plant.friction.ripple_cycles_per_rev: [8, 8]
      plant.arm.mass_kg: [23.902, 4.3844]
      plant.arm.inertia_kgm2: [1.74708, 0.12834]
      plant.arm.viscous_friction_nms: [6.47504, 0.49525]
      plant.actuation_delay_cycles: 3
      plant.encoder_counts_per_rev: [237037, 151704]
      field.speed_mps: 0.275
  - name: lhs-31
    # Fc x0.866, Fs/Fc 1.36, vs 0.00734, ripple 0.0641, n 10
    # m2 x1.36, I x1.42, Fv x2.33, delay 1, enc /1.68, V0 0.212
    set:
      plant.arm.coulomb_friction_nm: [6.20922, 1.50164]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 1.36
      plant.friction.stribeck_velocity_rad_s: [0.00734, 0.00734]
      plant.friction.ripple_fraction: 0.0641
      plant.friction.ripple_cycles_per_rev: [10, 10]
      plant.arm.mass_kg: [23.902, 5.2768]
      plant.arm.inertia_kgm2: [1.79772, 0.13206]
      plant.arm.viscous_friction_nms: [5.33104, 0.40775]
      plant.actuation_delay_cycles: 1
      plant.encoder_counts_per_rev: [609524, 390095]
      field.speed_mps: 0.212
  - name: lhs-32
    # Fc x2, Fs/Fc 1.07, vs 0.00513, ripple 0.187, n 22
    # m2 x1.39, I x1.06, Fv x1.93, delay 1, enc /1.59, V0 0.166
    set:
      plant.arm.coulomb_friction_nm: [14.34, 3.468]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 1.07
      plant.friction.stribeck_velocity_rad_s: [0.00513, 0.00513]
      plant.friction.ripple_fraction: 0.187
      plant.friction.ripple_cycles_per_rev: [22, 22]
      plant.arm.mass_kg: [23.902, 5.3932]
      plant.arm.inertia_kgm2: [1.34196, 0.09858]
      plant.arm.viscous_friction_nms: [4.41584, 0.33775]
      plant.actuation_delay_cycles: 1
      plant.encoder_counts_per_rev: [644025, 412176]
      field.speed_mps: 0.166
  - name: lhs-33
    # Fc x1.32, Fs/Fc 1.39, vs 0.0368, ripple 0.198, n 26
    # m2 x1.12, I x1.37, Fv x2.06, delay 1, enc /15.3, V0 0.17
    set:
      plant.arm.coulomb_friction_nm: [9.4644, 2.28888]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 1.39
      plant.friction.stribeck_velocity_rad_s: [0.0368, 0.0368]
      plant.friction.ripple_fraction: 0.198
      plant.friction.ripple_cycles_per_rev: [26, 26]
      plant.arm.mass_kg: [23.902, 4.3456]
      plant.arm.inertia_kgm2: [1.73442, 0.12741]
      plant.arm.viscous_friction_nms: [4.71328, 0.3605]
      plant.actuation_delay_cycles: 1
      plant.encoder_counts_per_rev: [66928, 42834]
      field.speed_mps: 0.17
  - name: lhs-34
    # Fc x1.14, Fs/Fc 1.6, vs 0.0423, ripple 0.0127, n 29
    # m2 x1.32, I x1.28, Fv x0.88, delay 3, enc /13.9, V0 0.178
    set:
      plant.arm.coulomb_friction_nm: [8.1738, 1.97676]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 1.6
      plant.friction.stribeck_velocity_rad_s: [0.0423, 0.0423]
      plant.friction.ripple_fraction: 0.0127
      plant.friction.ripple_cycles_per_rev: [29, 29]
      plant.arm.mass_kg: [23.902, 5.1216]
      plant.arm.inertia_kgm2: [1.62048, 0.11904]
      plant.arm.viscous_friction_nms: [2.01344, 0.154]
      plant.actuation_delay_cycles: 3
      plant.encoder_counts_per_rev: [73669, 47148]
      field.speed_mps: 0.178
  - name: lhs-35
    # Fc x2.75, Fs/Fc 2.21, vs 0.00893, ripple 0.228, n 25
    # m2 x1.21, I x1.33, Fv x0.591, delay 2, enc /12.7, V0 0.198
    set:
      plant.arm.coulomb_friction_nm: [19.7175, 4.7685]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 2.21
      plant.friction.stribeck_velocity_rad_s: [0.00893, 0.00893]
      plant.friction.ripple_fraction: 0.228
      plant.friction.ripple_cycles_per_rev: [25, 25]
      plant.arm.mass_kg: [23.902, 4.6948]
      plant.arm.inertia_kgm2: [1.68378, 0.12369]
      plant.arm.viscous_friction_nms: [1.35221, 0.103425]
      plant.actuation_delay_cycles: 2
      plant.encoder_counts_per_rev: [80630, 51603]
      field.speed_mps: 0.198
  - name: lhs-36
    # Fc x2.69, Fs/Fc 1.64, vs 0.025, ripple 0.293, n 17
    # m2 x1.26, I x1.01, Fv x1.17, delay 1, enc /9.81, V0 0.237
    set:
      plant.arm.coulomb_friction_nm: [19.2873, 4.66446]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 1.64
      plant.friction.stribeck_velocity_rad_s: [0.025, 0.025]
      plant.friction.ripple_fraction: 0.293
      plant.friction.ripple_cycles_per_rev: [17, 17]
      plant.arm.mass_kg: [23.902, 4.8888]
      plant.arm.inertia_kgm2: [1.27866, 0.09393]
      plant.arm.viscous_friction_nms: [2.67696, 0.20475]
      plant.actuation_delay_cycles: 1
      plant.encoder_counts_per_rev: [104383, 66805]
      field.speed_mps: 0.237
  - name: lhs-37
    # Fc x0.74, Fs/Fc 2.37, vs 0.0214, ripple 0.356, n 4
    # m2 x1.24, I x1.56, Fv x2.54, delay 0, enc /1.88, V0 0.101
    set:
      plant.arm.coulomb_friction_nm: [5.3058, 1.28316]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 2.37
      plant.friction.stribeck_velocity_rad_s: [0.0214, 0.0214]
      plant.friction.ripple_fraction: 0.356
      plant.friction.ripple_cycles_per_rev: [4, 4]
      plant.arm.mass_kg: [23.902, 4.8112]
      plant.arm.inertia_kgm2: [1.97496, 0.14508]
      plant.arm.viscous_friction_nms: [5.81152, 0.4445]
      plant.actuation_delay_cycles: 0
      plant.encoder_counts_per_rev: [544681, 348596]
      field.speed_mps: 0.101
  - name: lhs-38
    # Fc x1.83, Fs/Fc 1.06, vs 0.00667, ripple 0.237, n 9
    # m2 x1.4, I x1.39, Fv x1.58, delay 0, enc /2.74, V0 0.152
    set:
      plant.arm.coulomb_friction_nm: [13.1211, 3.17322]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 1.06
      plant.friction.stribeck_velocity_rad_s: [0.00667, 0.00667]
      plant.friction.ripple_fraction: 0.237
      plant.friction.ripple_cycles_per_rev: [9, 9]
      plant.arm.mass_kg: [23.902, 5.432]
      plant.arm.inertia_kgm2: [1.75974, 0.12927]
      plant.arm.viscous_friction_nms: [3.61504, 0.2765]
      plant.actuation_delay_cycles: 0
      plant.encoder_counts_per_rev: [373723, 239182]
      field.speed_mps: 0.152
  - name: lhs-39
    # Fc x2.98, Fs/Fc 2.04, vs 0.00555, ripple 0.342, n 27
    # m2 x1.04, I x1.25, Fv x2.9, delay 3, enc /2.87, V0 0.263
    set:
      plant.arm.coulomb_friction_nm: [21.3666, 5.16732]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 2.04
      plant.friction.stribeck_velocity_rad_s: [0.00555, 0.00555]
      plant.friction.ripple_fraction: 0.342
      plant.friction.ripple_cycles_per_rev: [27, 27]
      plant.arm.mass_kg: [23.902, 4.0352]
      plant.arm.inertia_kgm2: [1.5825, 0.11625]
      plant.arm.viscous_friction_nms: [6.6352, 0.5075]
      plant.actuation_delay_cycles: 3
      plant.encoder_counts_per_rev: [356794, 228348]
      field.speed_mps: 0.263
  - name: lhs-40
    # Fc x0.412, Fs/Fc 2.4, vs 0.0383, ripple 0.32, n 23
    # m2 x1.38, I x1.22, Fv x1.29, delay 1, enc /1.11, V0 0.205
    set:
      plant.arm.coulomb_friction_nm: [2.95404, 0.714408]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 2.4
      plant.friction.stribeck_velocity_rad_s: [0.0383, 0.0383]
      plant.friction.ripple_fraction: 0.32
      plant.friction.ripple_cycles_per_rev: [23, 23]
      plant.arm.mass_kg: [23.902, 5.3544]
      plant.arm.inertia_kgm2: [1.54452, 0.11346]
      plant.arm.viscous_friction_nms: [2.95152, 0.22575]
      plant.actuation_delay_cycles: 1
      plant.encoder_counts_per_rev: [922523, 590414]
      field.speed_mps: 0.205
  - name: lhs-41
    # Fc x2.61, Fs/Fc 2.08, vs 0.0474, ripple 0.294, n 19
    # m2 x1.15, I x1.09, Fv x2.28, delay 2, enc /7.5, V0 0.194
    set:
      plant.arm.coulomb_friction_nm: [18.7137, 4.52574]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 2.08
      plant.friction.stribeck_velocity_rad_s: [0.0474, 0.0474]
      plant.friction.ripple_fraction: 0.294
      plant.friction.ripple_cycles_per_rev: [19, 19]
      plant.arm.mass_kg: [23.902, 4.462]
      plant.arm.inertia_kgm2: [1.37994, 0.10137]
      plant.arm.viscous_friction_nms: [5.21664, 0.399]
      plant.actuation_delay_cycles: 2
      plant.encoder_counts_per_rev: [136533, 87381]
      field.speed_mps: 0.194
  - name: lhs-42
    # Fc x1.33, Fs/Fc 1.33, vs 0.0282, ripple 0.347, n 29
    # m2 x1.37, I x1.24, Fv x2.22, delay 3, enc /6.13, V0 0.12
    set:
      plant.arm.coulomb_friction_nm: [9.5361, 2.30622]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 1.33
      plant.friction.stribeck_velocity_rad_s: [0.0282, 0.0282]
      plant.friction.ripple_fraction: 0.347
      plant.friction.ripple_cycles_per_rev: [29, 29]
      plant.arm.mass_kg: [23.902, 5.3156]
      plant.arm.inertia_kgm2: [1.56984, 0.11532]
      plant.arm.viscous_friction_nms: [5.07936, 0.3885]
      plant.actuation_delay_cycles: 3
      plant.encoder_counts_per_rev: [167047, 106910]
      field.speed_mps: 0.12
  - name: lhs-43
    # Fc x1.54, Fs/Fc 1.03, vs 0.0116, ripple 0.131, n 23
    # m2 x1.36, I x1.36, Fv x0.555, delay 2, enc /1.34, V0 0.126
    set:
      plant.arm.coulomb_friction_nm: [11.0418, 2.67036]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 1.03
      plant.friction.stribeck_velocity_rad_s: [0.0116, 0.0116]
      plant.friction.ripple_fraction: 0.131
      plant.friction.ripple_cycles_per_rev: [23, 23]
      plant.arm.mass_kg: [23.902, 5.2768]
      plant.arm.inertia_kgm2: [1.72176, 0.12648]
      plant.arm.viscous_friction_nms: [1.26984, 0.097125]
      plant.actuation_delay_cycles: 2
      plant.encoder_counts_per_rev: [764179, 489075]
      field.speed_mps: 0.126
  - name: lhs-44
    # Fc x1.53, Fs/Fc 1.49, vs 0.0105, ripple 0.392, n 18
    # m2 x1.44, I x1.53, Fv x0.701, delay 1, enc /12.1, V0 0.202
    set:
      plant.arm.coulomb_friction_nm: [10.9701, 2.65302]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 1.49
      plant.friction.stribeck_velocity_rad_s: [0.0105, 0.0105]
      plant.friction.ripple_fraction: 0.392
      plant.friction.ripple_cycles_per_rev: [18, 18]
      plant.arm.mass_kg: [23.902, 5.5872]
      plant.arm.inertia_kgm2: [1.93698, 0.14229]
      plant.arm.viscous_friction_nms: [1.60389, 0.122675]
      plant.actuation_delay_cycles: 1
      plant.encoder_counts_per_rev: [84628, 54162]
      field.speed_mps: 0.202
  - name: lhs-45
    # Fc x2.27, Fs/Fc 2.34, vs 0.0322, ripple 0.0921, n 19
    # m2 x1.16, I x1.52, Fv x2.07, delay 2, enc /1.78, V0 0.296
    set:
      plant.arm.coulomb_friction_nm: [16.2759, 3.93618]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 2.34
      plant.friction.stribeck_velocity_rad_s: [0.0322, 0.0322]
      plant.friction.ripple_fraction: 0.0921
      plant.friction.ripple_cycles_per_rev: [19, 19]
      plant.arm.mass_kg: [23.902, 4.5008]
      plant.arm.inertia_kgm2: [1.92432, 0.14136]
      plant.arm.viscous_friction_nms: [4.73616, 0.36225]
      plant.actuation_delay_cycles: 2
      plant.encoder_counts_per_rev: [575281, 368180]
      field.speed_mps: 0.296
  - name: lhs-46
    # Fc x0.956, Fs/Fc 1.82, vs 0.0333, ripple 0.127, n 30
    # m2 x1.05, I x1.28, Fv x2.49, delay 1, enc /3.38, V0 0.105
    set:
      plant.arm.coulomb_friction_nm: [6.85452, 1.6577]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 1.82
      plant.friction.stribeck_velocity_rad_s: [0.0333, 0.0333]
      plant.friction.ripple_fraction: 0.127
      plant.friction.ripple_cycles_per_rev: [30, 30]
      plant.arm.mass_kg: [23.902, 4.074]
      plant.arm.inertia_kgm2: [1.62048, 0.11904]
      plant.arm.viscous_friction_nms: [5.69712, 0.43575]
      plant.actuation_delay_cycles: 1
      plant.encoder_counts_per_rev: [302959, 193893]
      field.speed_mps: 0.105
  - name: lhs-47
    # Fc x2.42, Fs/Fc 1.26, vs 0.0137, ripple 0.0531, n 13
    # m2 x1.34, I x1.46, Fv x1.21, delay 1, enc /3.53, V0 0.147
    set:
      plant.arm.coulomb_friction_nm: [17.3514, 4.19628]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 1.26
      plant.friction.stribeck_velocity_rad_s: [0.0137, 0.0137]
      plant.friction.ripple_fraction: 0.0531
      plant.friction.ripple_cycles_per_rev: [13, 13]
      plant.arm.mass_kg: [23.902, 5.1992]
      plant.arm.inertia_kgm2: [1.84836, 0.13578]
      plant.arm.viscous_friction_nms: [2.76848, 0.21175]
      plant.actuation_delay_cycles: 1
      plant.encoder_counts_per_rev: [290085, 185654]
      field.speed_mps: 0.147
  - name: lhs-48
    # Fc x1.04, Fs/Fc 1.5, vs 0.00791, ripple 0.177, n 14
    # m2 x1.49, I x1.46, Fv x1.13, delay 2, enc /11.7, V0 0.253
    set:
      plant.arm.coulomb_friction_nm: [7.4568, 1.80336]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 1.5
      plant.friction.stribeck_velocity_rad_s: [0.00791, 0.00791]
      plant.friction.ripple_fraction: 0.177
      plant.friction.ripple_cycles_per_rev: [14, 14]
      plant.arm.mass_kg: [23.902, 5.7812]
      plant.arm.inertia_kgm2: [1.84836, 0.13578]
      plant.arm.viscous_friction_nms: [2.58544, 0.19775]
      plant.actuation_delay_cycles: 2
      plant.encoder_counts_per_rev: [87521, 56014]
      field.speed_mps: 0.253
  - name: lhs-49
    # Fc x2.64, Fs/Fc 1.24, vs 0.0224, ripple 0.224, n 10
    # m2 x1.02, I x1.03, Fv x0.897, delay 3, enc /9.47, V0 0.116
    set:
      plant.arm.coulomb_friction_nm: [18.9288, 4.57776]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 1.24
      plant.friction.stribeck_velocity_rad_s: [0.0224, 0.0224]
      plant.friction.ripple_fraction: 0.224
      plant.friction.ripple_cycles_per_rev: [10, 10]
      plant.arm.mass_kg: [23.902, 3.9576]
      plant.arm.inertia_kgm2: [1.30398, 0.09579]
      plant.arm.viscous_friction_nms: [2.05234, 0.156975]
      plant.actuation_delay_cycles: 3
      plant.encoder_counts_per_rev: [108131, 69204]
      field.speed_mps: 0.116
  - name: lhs-50
    # Fc x1.66, Fs/Fc 1.43, vs 0.0405, ripple 0.00347, n 5
    # m2 x1.28, I x1.39, Fv x0.632, delay 3, enc /2.25, V0 0.249
    set:
      plant.arm.coulomb_friction_nm: [11.9022, 2.87844]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 1.43
      plant.friction.stribeck_velocity_rad_s: [0.0405, 0.0405]
      plant.friction.ripple_fraction: 0.00347
      plant.friction.ripple_cycles_per_rev: [5, 5]
      plant.arm.mass_kg: [23.902, 4.9664]
      plant.arm.inertia_kgm2: [1.75974, 0.12927]
      plant.arm.viscous_friction_nms: [1.44602, 0.1106]
      plant.actuation_delay_cycles: 3
      plant.encoder_counts_per_rev: [455111, 291271]
      field.speed_mps: 0.249
  - name: lhs-51
    # Fc x1.72, Fs/Fc 2.08, vs 0.017, ripple 0.399, n 16
    # m2 x1.14, I x1.44, Fv x1.87, delay 3, enc /14.9, V0 0.255
    set:
      plant.arm.coulomb_friction_nm: [12.3324, 2.98248]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 2.08
      plant.friction.stribeck_velocity_rad_s: [0.017, 0.017]
      plant.friction.ripple_fraction: 0.399
      plant.friction.ripple_cycles_per_rev: [16, 16]
      plant.arm.mass_kg: [23.902, 4.4232]
      plant.arm.inertia_kgm2: [1.82304, 0.13392]
      plant.arm.viscous_friction_nms: [4.27856, 0.32725]
      plant.actuation_delay_cycles: 3
      plant.encoder_counts_per_rev: [68725, 43984]
      field.speed_mps: 0.255
  - name: lhs-52
    # Fc x2.28, Fs/Fc 1.99, vs 0.00746, ripple 0.21, n 15
    # m2 x1.45, I x1.11, Fv x1.85, delay 0, enc /3.15, V0 0.209
    set:
      plant.arm.coulomb_friction_nm: [16.3476, 3.95352]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 1.99
      plant.friction.stribeck_velocity_rad_s: [0.00746, 0.00746]
      plant.friction.ripple_fraction: 0.21
      plant.friction.ripple_cycles_per_rev: [15, 15]
      plant.arm.mass_kg: [23.902, 5.626]
      plant.arm.inertia_kgm2: [1.40526, 0.10323]
      plant.arm.viscous_friction_nms: [4.2328, 0.32375]
      plant.actuation_delay_cycles: 0
      plant.encoder_counts_per_rev: [325079, 208051]
      field.speed_mps: 0.209
  - name: lhs-53
    # Fc x2.53, Fs/Fc 1.72, vs 0.00846, ripple 0.138, n 9
    # m2 x1.29, I x1.17, Fv x0.667, delay 1, enc /1.46, V0 0.184
    set:
      plant.arm.coulomb_friction_nm: [18.1401, 4.38702]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 1.72
      plant.friction.stribeck_velocity_rad_s: [0.00846, 0.00846]
      plant.friction.ripple_fraction: 0.138
      plant.friction.ripple_cycles_per_rev: [9, 9]
      plant.arm.mass_kg: [23.902, 5.0052]
      plant.arm.inertia_kgm2: [1.48122, 0.10881]
      plant.arm.viscous_friction_nms: [1.5261, 0.116725]
      plant.actuation_delay_cycles: 1
      plant.encoder_counts_per_rev: [701370, 448877]
      field.speed_mps: 0.184
  - name: lhs-54
    # Fc x2.71, Fs/Fc 1.73, vs 0.00946, ripple 0.0221, n 5
    # m2 x1.1, I x1.06, Fv x1.26, delay 0, enc /6.65, V0 0.247
    set:
      plant.arm.coulomb_friction_nm: [19.4307, 4.69914]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 1.73
      plant.friction.stribeck_velocity_rad_s: [0.00946, 0.00946]
      plant.friction.ripple_fraction: 0.0221
      plant.friction.ripple_cycles_per_rev: [5, 5]
      plant.arm.mass_kg: [23.902, 4.268]
      plant.arm.inertia_kgm2: [1.34196, 0.09858]
      plant.arm.viscous_friction_nms: [2.88288, 0.2205]
      plant.actuation_delay_cycles: 0
      plant.encoder_counts_per_rev: [153985, 98550]
      field.speed_mps: 0.247
  - name: lhs-55
    # Fc x0.498, Fs/Fc 1.17, vs 0.0235, ripple 0.328, n 22
    # m2 x1.02, I x1.23, Fv x1.79, delay 3, enc /3.86, V0 0.272
    set:
      plant.arm.coulomb_friction_nm: [3.57066, 0.863532]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 1.17
      plant.friction.stribeck_velocity_rad_s: [0.0235, 0.0235]
      plant.friction.ripple_fraction: 0.328
      plant.friction.ripple_cycles_per_rev: [22, 22]
      plant.arm.mass_kg: [23.902, 3.9576]
      plant.arm.inertia_kgm2: [1.55718, 0.11439]
      plant.arm.viscous_friction_nms: [4.09552, 0.31325]
      plant.actuation_delay_cycles: 3
      plant.encoder_counts_per_rev: [265285, 169782]
      field.speed_mps: 0.272
  - name: lhs-56
    # Fc x1.24, Fs/Fc 2.27, vs 0.0252, ripple 0.264, n 27
    # m2 x1.25, I x1.1, Fv x1.97, delay 0, enc /10.9, V0 0.238
    set:
      plant.arm.coulomb_friction_nm: [8.8908, 2.15016]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 2.27
      plant.friction.stribeck_velocity_rad_s: [0.0252, 0.0252]
      plant.friction.ripple_fraction: 0.264
      plant.friction.ripple_cycles_per_rev: [27, 27]
      plant.arm.mass_kg: [23.902, 4.85]
      plant.arm.inertia_kgm2: [1.3926, 0.1023]
      plant.arm.viscous_friction_nms: [4.50736, 0.34475]
      plant.actuation_delay_cycles: 0
      plant.encoder_counts_per_rev: [93945, 60125]
      field.speed_mps: 0.238
  - name: lhs-57
    # Fc x1.4, Fs/Fc 1.57, vs 0.00533, ripple 0.305, n 16
    # m2 x1.48, I x1.19, Fv x2.65, delay 1, enc /1.71, V0 0.261
    set:
      plant.arm.coulomb_friction_nm: [10.038, 2.4276]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 1.57
      plant.friction.stribeck_velocity_rad_s: [0.00533, 0.00533]
      plant.friction.ripple_fraction: 0.305
      plant.friction.ripple_cycles_per_rev: [16, 16]
      plant.arm.mass_kg: [23.902, 5.7424]
      plant.arm.inertia_kgm2: [1.50654, 0.11067]
      plant.arm.viscous_friction_nms: [6.0632, 0.46375]
      plant.actuation_delay_cycles: 1
      plant.encoder_counts_per_rev: [598830, 383251]
      field.speed_mps: 0.261
  - name: lhs-58
    # Fc x0.453, Fs/Fc 1.62, vs 0.023, ripple 0.0282, n 7
    # m2 x1.35, I x1.14, Fv x1, delay 1, enc /10.1, V0 0.138
    set:
      plant.arm.coulomb_friction_nm: [3.24801, 0.785502]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 1.62
      plant.friction.stribeck_velocity_rad_s: [0.023, 0.023]
      plant.friction.ripple_fraction: 0.0282
      plant.friction.ripple_cycles_per_rev: [7, 7]
      plant.arm.mass_kg: [23.902, 5.238]
      plant.arm.inertia_kgm2: [1.44324, 0.10602]
      plant.arm.viscous_friction_nms: [2.288, 0.175]
      plant.actuation_delay_cycles: 1
      plant.encoder_counts_per_rev: [101386, 64887]
      field.speed_mps: 0.138
  - name: lhs-59
    # Fc x2.32, Fs/Fc 2.02, vs 0.0188, ripple 0.357, n 1
    # m2 x1.41, I x1.19, Fv x1.35, delay 2, enc /6.94, V0 0.147
    set:
      plant.arm.coulomb_friction_nm: [16.6344, 4.02288]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 2.02
      plant.friction.stribeck_velocity_rad_s: [0.0188, 0.0188]
      plant.friction.ripple_fraction: 0.357
      plant.friction.ripple_cycles_per_rev: [1, 1]
      plant.arm.mass_kg: [23.902, 5.4708]
      plant.arm.inertia_kgm2: [1.50654, 0.11067]
      plant.arm.viscous_friction_nms: [3.0888, 0.23625]
      plant.actuation_delay_cycles: 2
      plant.encoder_counts_per_rev: [147550, 94432]
      field.speed_mps: 0.147
  - name: lhs-60
    # Fc x1.46, Fs/Fc 1.91, vs 0.0263, ripple 0.281, n 25
    # m2 x1.09, I x1.59, Fv x1.63, delay 2, enc /7.79, V0 0.129
    set:
      plant.arm.coulomb_friction_nm: [10.4682, 2.53164]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 1.91
      plant.friction.stribeck_velocity_rad_s: [0.0263, 0.0263]
      plant.friction.ripple_fraction: 0.281
      plant.friction.ripple_cycles_per_rev: [25, 25]
      plant.arm.mass_kg: [23.902, 4.2292]
      plant.arm.inertia_kgm2: [2.01294, 0.14787]
      plant.arm.viscous_friction_nms: [3.72944, 0.28525]
      plant.actuation_delay_cycles: 2
      plant.encoder_counts_per_rev: [131451, 84128]
      field.speed_mps: 0.129
  - name: lhs-61
    # Fc x1.16, Fs/Fc 1.28, vs 0.0195, ripple 0.0792, n 4
    # m2 x1.19, I x1.34, Fv x2.5, delay 1, enc /8.95, V0 0.173
    set:
      plant.arm.coulomb_friction_nm: [8.3172, 2.01144]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 1.28
      plant.friction.stribeck_velocity_rad_s: [0.0195, 0.0195]
      plant.friction.ripple_fraction: 0.0792
      plant.friction.ripple_cycles_per_rev: [4, 4]
      plant.arm.mass_kg: [23.902, 4.6172]
      plant.arm.inertia_kgm2: [1.69644, 0.12462]
      plant.arm.viscous_friction_nms: [5.72, 0.4375]
      plant.actuation_delay_cycles: 1
      plant.encoder_counts_per_rev: [114413, 73225]
      field.speed_mps: 0.173
  - name: lhs-62
    # Fc x0.534, Fs/Fc 2.16, vs 0.00614, ripple 0.0418, n 24
    # m2 x1.04, I x1.15, Fv x2.17, delay 2, enc /2.11, V0 0.287
    set:
      plant.arm.coulomb_friction_nm: [3.82878, 0.925956]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 2.16
      plant.friction.stribeck_velocity_rad_s: [0.00614, 0.00614]
      plant.friction.ripple_fraction: 0.0418
      plant.friction.ripple_cycles_per_rev: [24, 24]
      plant.arm.mass_kg: [23.902, 4.0352]
      plant.arm.inertia_kgm2: [1.4559, 0.10695]
      plant.arm.viscous_friction_nms: [4.96496, 0.37975]
      plant.actuation_delay_cycles: 2
      plant.encoder_counts_per_rev: [485308, 310597]
      field.speed_mps: 0.287
  - name: lhs-63
    # Fc x2.94, Fs/Fc 1.98, vs 0.0141, ripple 0.319, n 29
    # m2 x1.1, I x1.25, Fv x1.46, delay 2, enc /2.99, V0 0.227
    set:
      plant.arm.coulomb_friction_nm: [21.0798, 5.09796]
      plant.friction.model: stribeck
      plant.friction.static_ratio: 1.98
      plant.friction.stribeck_velocity_rad_s: [0.0141, 0.0141]
      plant.friction.ripple_fraction: 0.319
      plant.friction.ripple_cycles_per_rev: [29, 29]
      plant.arm.mass_kg: [23.902, 4.268]
      plant.arm.inertia_kgm2: [1.5825, 0.11625]
      plant.arm.viscous_friction_nms: [3.34048, 0.2555]
      plant.actuation_delay_cycles: 2
      plant.encoder_counts_per_rev: [342475, 219184]
      field.speed_mps: 0.227
