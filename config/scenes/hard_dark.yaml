# Hard surface: dark, dull mill scale. The plate of plate.yaml (tilted 15
# degrees so no highlight is in view) with an albedo of 0.06 and a faint,
# broad gloss: full white lifts it only about 23 DN over the dark frame (ten
# times the noise; the pattern's dark half is lost in it). Tests the matcher's
# unlit threshold (matcher.min_swing_dn) and its precision at low signal.
# Robot base frame, mm.
name: hard_dark
objects:
  - type: plane
    size_mm: [900, 800]
    position_mm: [0, 0, 0]
    rotation_deg: [15, 0, 0]
    material: {albedo: 0.06, specular: 0.03, shininess: 40}
