# A fillet seam: two plates (120 x 300 mm) at 90 degrees forming an inside
# corner (a T-joint turned 45 degrees), the corner line along robot y at
# x = 0, z = -20, each plate 45 degrees to the vertical so the head sees both
# faces well and the projector's mirror reflection leaves sideways. The left
# plate runs 1 mm past the corner under the right one (no slit between them).
# On a matte table. Robot base frame, mm. Truth: the corner line.
name: fillet
objects:
  - type: plane                           # table
    size_mm: [700, 600]
    position_mm: [0, 0, -21]
    material: {albedo: 0.35, specular: 0.05, shininess: 20}
  - type: plane                           # left plate, x < 0, normal (1, 0, 1)/sqrt 2
    size_mm: [121, 300]
    position_mm: [-42.073, 0, 22.073]     # corner + 59.5 mm up its slope
    rotation_deg: [0, 45, 0]
    material: {albedo: 0.45, specular: 0.25, shininess: 300}
  - type: plane                           # right plate, x > 0, normal (-1, 0, 1)/sqrt 2
    size_mm: [120, 300]
    position_mm: [42.426, 0, 22.426]      # corner + 60 mm up its slope
    rotation_deg: [0, -45, 0]
    material: {albedo: 0.45, specular: 0.25, shininess: 300}
seams:
  - type: fillet
    line: {from_mm: [0, -150, -20], to_mm: [0, 150, -20]}
