# A steel block on a matte table: depth edges, projector shadows, occlusions.
name: box
objects:
  - type: plane
    size_mm: [1200, 1000]
    position_mm: [0, 0, -40]
    material: {albedo: 0.35, specular: 0.05, shininess: 20}
  - type: box
    size_mm: [160, 120, 60]
    position_mm: [20, 10, -10]
    rotation_deg: [0, 0, 15]
    material: {albedo: 0.45, specular: 0.3, shininess: 300}
