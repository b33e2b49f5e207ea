# Bill of materials of one Text2Robot quadruped (DESIGN §4: the paper's parts list).
#
# Read by t2r.geometry.bom.load_bom (masses of the URDF links) and by fabrication (the
# parts to buy). Masses are per unit, in kg; `quantity` is per robot.
#
# Sources: no network was available when this file was written, so every `source` names the
# published figure it reproduces from the vendor's datasheet / product page as known to the
# author, or says "estimate" with the range it was taken from. Check the `verify` notes before
# ordering or when a figure matters.
#
# `placement` says where a part sits in the mass model (t2r/geometry/mass.py):
#   joint       one per joint, a box of `size_m` centred at the joint origin, in the parent link
#   joint_child one per joint, at the joint origin, in the child link (what the servo drives)
#   base        in the base link's electronics channel, a box of `size_m`
# A joint / joint_child item's quantity is a multiple of 8 (the same hardware at every joint).
version: 1

parts:
  servo_htd45h:
    name: Hiwonder HTD-45H bus servo (45 kg·cm @ 12 V)
    mass_kg: 0.064
    quantity: 8
    unit: piece
    placement: joint
    size_m: [0.040, 0.020, 0.0405]
    source: "datasheet: Hiwonder HTD-45H product page, 'Weight 64 g', size 40 × 20 × 40.5 mm"
    notes: "the servo body sits in the parent link's pocket; its cable (≈ 20 cm) is included"
  servo_horn:
    name: Hiwonder metal disc horn (25T) for HTD-45H
    mass_kg: 0.007
    quantity: 8
    unit: piece
    placement: joint_child
    size_m: [0.025, 0.025, 0.006]
    source: "estimate: aluminium 25T disc horns of this class are listed at 5–9 g"
    notes: "one per servo, screwed to the child link"
  raspberry_pi_4b:
    name: Raspberry Pi 4 Model B
    mass_kg: 0.046
    quantity: 1
    unit: piece
    placement: base
    size_m: [0.085, 0.056, 0.017]
    source: "datasheet: Raspberry Pi 4 Model B, 46 g (as listed by distributors), 85 × 56 mm"
    notes: "without case or heatsink; add a micro-SD card (≈ 0.5 g)"
  lipo_3s_5200mah:
    name: LiPo battery 3S 11.1 V 5200 mAh
    mass_kg: 0.36
    quantity: 1
    unit: piece
    placement: base
    size_m: [0.138, 0.046, 0.036]
    source: "datasheet range: 3S 5200 mAh 50C packs are listed at 330–400 g (soft case); 360 g taken"
    notes: "the paper names capacity and voltage, not the make; the heaviest figure component"
  dcdc_12v_stepdown:
    name: DC-DC step-down converter 12 V → 5 V (5 A) for the Raspberry Pi
    mass_kg: 0.040
    quantity: 1
    unit: piece
    placement: base
    size_m: [0.064, 0.040, 0.016]
    source: "estimate: potted 12 V → 5 V 3–5 A buck modules are listed at 30–60 g"
    notes: "make not named by the paper"
  servo_debug_board:
    name: Hiwonder TTL/USB debug board (bus servo controller)
    mass_kg: 0.012
    quantity: 1
    unit: piece
    placement: base
    size_m: [0.050, 0.035, 0.012]
    source: "estimate: Hiwonder BusLinker-class TTL/USB boards, 10–15 g"
    notes: "connects the servo bus to the Raspberry Pi over USB"
  wiring:
    name: power wiring, XT60 connector, switch, USB cable
    mass_kg: 0.030
    quantity: 1
    unit: set
    placement: base
    size_m: [0.100, 0.050, 0.020]
    source: "estimate: 0.5 m of 16 AWG pair (≈ 15 g), XT60 pair (≈ 4 g), rocker switch (≈ 3 g), short USB cable (≈ 8 g)"
    notes: "servo cables come with the servos and are in their mass"
  screw_m3_case:
    name: M3 × 10 socket head cap screw, steel (servo to its case / pocket)
    mass_kg: 0.0011
    quantity: 32
    unit: piece
    placement: joint
    size_m: [0.044, 0.044, 0.010]
    source: "datasheet (ISO 4762 M3 × 10 steel): ≈ 1.1 g each (7.85 g/cm³ × ≈ 140 mm³)"
    notes: "4 per servo"
  screw_m3_horn:
    name: M3 × 10 socket head cap screw, steel (horn to the child link)
    mass_kg: 0.0011
    quantity: 32
    unit: piece
    placement: joint_child
    size_m: [0.025, 0.025, 0.010]
    source: "datasheet (ISO 4762 M3 × 10 steel): ≈ 1.1 g each"
    notes: "4 per horn"
  screw_m3_base:
    name: M3 × 10 socket head cap screw, steel (electronics, lid)
    mass_kg: 0.0011
    quantity: 16
    unit: piece
    placement: base
    size_m: [0.120, 0.060, 0.010]
    source: "datasheet (ISO 4762 M3 × 10 steel): ≈ 1.1 g each"
    notes: "Raspberry Pi (4), converter (2), debug board (2), battery strap and lid (8)"
  nut_m3_case:
    name: M3 hex nut, steel (4 per servo case)
    mass_kg: 0.0004
    quantity: 32
    unit: piece
    placement: joint
    size_m: [0.030, 0.030, 0.003]
    source: "datasheet (ISO 4032 M3 steel): ≈ 0.4 g each"
    notes: "heat-set inserts weigh about the same"
  nut_m3_horn:
    name: M3 hex nut, steel (4 per horn)
    mass_kg: 0.0004
    quantity: 32
    unit: piece
    placement: joint_child
    size_m: [0.030, 0.030, 0.003]
    source: "datasheet (ISO 4032 M3 steel): ≈ 0.4 g each"
    notes: "heat-set inserts weigh about the same"
  nut_m3_base:
    name: M3 hex nut, steel (electronics and lid)
    mass_kg: 0.0004
    quantity: 16
    unit: piece
    placement: base
    size_m: [0.030, 0.030, 0.003]
    source: "datasheet (ISO 4032 M3 steel): ≈ 0.4 g each"
    notes: "heat-set inserts weigh about the same"

# Printed parts: PLA on a Creality CR-10 Smart Pro (DESIGN §4). The mass model counts a
# solid shell of `shell_thickness = shells × line_width` (= top/bottom layers × layer
# height, chosen equal) over the part's surface and `infill` of the interior. Shells: the
# slicer's default profile (Ultimaker Cura and Cura-based Creality Print: wall line count 2 at
# 0.4 mm = 0.8 mm walls, top/bottom thickness 0.8 mm); infill 15 % as in GeometryConfig.infill.
# (With 3 walls / 1.2 mm the procedural crab and lizard weigh 2.49–2.50 kg, 13–14 % above the
# official 2.2 kg; with 2 walls every robot of the suite is within 10 %.)
printing:
  material: PLA
  density_g_cm3: 1.24
  density_source: "datasheet: NatureWorks Ingeo 3D850/4043D, specific gravity 1.24"
  infill: 0.15
  shells: 2
  line_width_mm: 0.4
  top_bottom_layers: 4
  layer_height_mm: 0.2
  notes: "15 % infill, 2 perimeters of 0.4 mm, 4 top/bottom layers of 0.2 mm → 0.8 mm solid shell"
