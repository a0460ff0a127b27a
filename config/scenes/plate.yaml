# A flat steel plate about 600 mm below the head, tilted 15 degrees so the
# projector's mirror reflection falls outside the cameras' view (as an
# integrator would mount it). Robot base frame, mm.
name: plate
objects:
  - type: plane
    size_mm: [900, 800]
    position_mm: [0, 0, 0]
    rotation_deg: [15, 0, 0]
    material: {albedo: 0.45, specular: 0.30, shininess: 300}
