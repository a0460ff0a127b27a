# A steel pipe lying on a plate: a curved shiny surface with a specular line.
name: pipe
objects:
  - type: plane
    size_mm: [1200, 1000]
    position_mm: [0, 0, -40]
    material: {albedo: 0.4, specular: 0.2, shininess: 200}
  - type: cylinder
    radius_mm: 45
    length_mm: 400
    position_mm: [0, 0, 5]
    rotation_deg: [0, 90, 20]
    material: {albedo: 0.45, specular: 0.3, shininess: 300}
